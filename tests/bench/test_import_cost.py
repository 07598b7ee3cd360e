"""``import bench`` loads python-can without asammdf (python-can would import it for an MF4
logger the bench never uses: half a second of CPU per process), and asammdf still imports."""

from __future__ import annotations

import subprocess
import sys


def test_python_can_loads_without_asammdf_and_asammdf_still_imports() -> None:
    code = ("import sys, bench, can; assert 'can' in sys.modules; "
            "assert 'asammdf' not in sys.modules, 'asammdf was imported'; "
            "import can.interfaces.virtual; "
            "from asammdf import MDF; print('ok', MDF.__name__)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["ok", "MDF"]
