"""``bench.clocks.raise_priority``: a real-time run's nice value and SCHED_FIFO policy, taken
where the process may, and the line it records either way (in a fresh process each: a priority
sticks)."""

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
print(os.getpriority(os.PRIO_PROCESS, 0), os.sched_getscheduler(0),
      os.sched_getparam(0).sched_priority)
"""


def _raise(*args: str) -> list[str]:
    done = subprocess.run([sys.executable, "-c", RAISE, *args], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    return done.stdout.splitlines()


@pytest.mark.skipif(os.geteuid() != 0, reason="raising a nice value needs root here")
def test_root_raises_it_to_minus_ten_and_sched_fifo_10() -> None:
    line, scheduling = _raise()
    assert line == (f"at nice -10 (raised from {os.getpriority(os.PRIO_PROCESS, 0)}) and "
                    "SCHED_FIFO priority 10")
    assert scheduling.split() == ["-10", str(os.SCHED_FIFO), "10"]


@pytest.mark.skipif(os.geteuid() != 0, reason="dropping to another user needs root here")
def test_an_ordinary_user_keeps_its_priority_and_says_why() -> None:
    line, scheduling = _raise("65534")
    nice, policy, _ = scheduling.split()
    assert line.startswith(f"at nice {nice} (raising it to -10 needs root or CAP_SYS_NICE: ")
    assert "; not SCHED_FIFO (priority 10 needs root, CAP_SYS_NICE or an RLIMIT_RTPRIO" in line
    assert int(nice) > -10 and int(policy) == os.SCHED_OTHER


RUN_IN_PROCESS = """
import os, sys
from bench.session.bench_run import execute
def scheduling():
    return (os.getpriority(os.PRIO_PROCESS, 0), os.sched_getscheduler(0),
            os.sched_getparam(0).sched_priority)
before = scheduling()
result, _ = execute("step-load", realtime=True, out=__import__("pathlib").Path(sys.argv[1]),
                    overrides=("protocol.duration_s=0.3", "protocol.step_time_s=0.1",
                               "limits.max_lateness_s=2.0", "limits.watchdog_ticks=50"),
                    signals=False)
print(repr(before))
print(repr(scheduling()))
"""


@pytest.mark.skipif(os.geteuid() != 0, reason="raising a nice value needs root here")
def test_an_in_process_run_gives_its_caller_its_priority_back(tmp_path) -> None:
    done = subprocess.run([sys.executable, "-c", RUN_IN_PROCESS, str(tmp_path / "run")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    before, after = done.stdout.splitlines()[-2:]
    assert after == before, done.stdout
    assert before.split(", ")[1] == str(os.SCHED_OTHER), before  # the run raised it: FIFO
