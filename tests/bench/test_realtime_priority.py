"""``bench.clocks.raise_priority``: a real-time run's nice value, raised where the process may,
and the line it records either way (in a fresh process each: a nice value sticks)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

RAISE = """
import os, sys
from bench.clocks import raise_priority
if len(sys.argv) > 1:
    os.setuid(int(sys.argv[1]))  # an ordinary user: no CAP_SYS_NICE
print(raise_priority())
print(os.getpriority(os.PRIO_PROCESS, 0))
"""


def _raise(*args: str) -> list[str]:
    done = subprocess.run([sys.executable, "-c", RAISE, *args], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    return done.stdout.splitlines()


@pytest.mark.skipif(os.geteuid() != 0, reason="raising a nice value needs root here")
def test_root_raises_it_to_minus_ten() -> None:
    line, nice = _raise()
    assert line == f"at nice -10 (raised from {os.getpriority(os.PRIO_PROCESS, 0)})"
    assert nice == "-10"


@pytest.mark.skipif(os.geteuid() != 0, reason="dropping to another user needs root here")
def test_an_ordinary_user_keeps_its_priority_and_says_why() -> None:
    line, nice = _raise("65534")
    assert line.startswith(f"at nice {nice} (raising it to -10 needs root or CAP_SYS_NICE: ")
    assert int(nice) > -10


RUN_IN_PROCESS = """
import os, sys
from bench.session.bench_run import execute
before = os.getpriority(os.PRIO_PROCESS, 0)
result, _ = execute("step-load", realtime=True, out=__import__("pathlib").Path(sys.argv[1]),
                    overrides=("protocol.duration_s=0.3", "protocol.step_time_s=0.1",
                               "limits.max_lateness_s=2.0", "limits.watchdog_ticks=50"),
                    signals=False)
print(before, os.getpriority(os.PRIO_PROCESS, 0))
"""


@pytest.mark.skipif(os.geteuid() != 0, reason="raising a nice value needs root here")
def test_an_in_process_run_gives_its_caller_its_priority_back(tmp_path) -> None:
    done = subprocess.run([sys.executable, "-c", RUN_IN_PROCESS, str(tmp_path / "run")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    before, after = done.stdout.split()[-2:]
    assert after == before, done.stdout
