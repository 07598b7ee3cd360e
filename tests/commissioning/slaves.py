"""The commissioning tests' peers: a pymodbus serial slave script started in another process
(its first line says ``ready``), and ``bench`` itself as a process, as a user runs it."""

from __future__ import annotations

import contextlib
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.processes import Child

START_TIMEOUT_S = 60.0  # pymodbus imports in a few seconds alone; generous on a shared VM


@contextlib.contextmanager
def pymodbus_slave(script: Path, link: Path) -> Iterator[Path]:
    """``script LINK`` running until the block ends; yields ``link``, its pty's symlink."""
    child = Child([sys.executable, str(script), str(link)], name=f"pymodbus slave {script.name}",
                  cwd=script.parent)
    try:
        line = child.next_line(START_TIMEOUT_S, "no line saying it is ready")
        if line.strip() != "ready":
            child.stop()
            pytest.fail(f"pymodbus slave did not start: {line!r}; stderr: {child.stderr}")
        yield link
    finally:
        child.stop()


def bench(*args: str) -> subprocess.CompletedProcess[str]:
    """``python -m bench ARGS``, its output captured."""
    return subprocess.run([sys.executable, "-m", "bench", *args], capture_output=True,
                          text=True, timeout=60)
