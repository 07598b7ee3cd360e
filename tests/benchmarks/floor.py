"""The floor a machine sets for real-time lateness: the bench's deadline wait with no work."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

LOOP = """
import json, sys
from bench.clocks import RealTimeClock, raise_priority
raise_priority()  # the priority a real-time run takes: the floor is measured at the same one
clock = RealTimeClock(float(sys.argv[2]))
clock.start()
print(json.dumps([clock.wait_for(k) for k in range(int(sys.argv[1]))]))
"""


def bare_deadline_loop_lateness(ticks: int = 500, tick_hz: float = 100.0) -> np.ndarray:
    """The floor the machine sets: the same deadline wait (``RealTimeClock``) with no work, in
    a process of its own at the priority a real-time run takes (``bench.clocks.raise_priority``)."""
    done = subprocess.run([sys.executable, "-c", LOOP, str(ticks), str(tick_hz)],
                          capture_output=True, text=True, timeout=60 + 2 * ticks / tick_hz)
    assert done.returncode == 0, done.stderr
    return np.array(json.loads(done.stdout))


def lateness_figures(late_s: np.ndarray) -> dict[str, float]:
    """p50, p99 and max of a lateness series, in ms."""
    return {"p50_ms": round(float(np.quantile(late_s, 0.5)) * 1e3, 3),
            "p99_ms": round(float(np.quantile(late_s, 0.99)) * 1e3, 3),
            "max_ms": round(float(late_s.max()) * 1e3, 3)}
