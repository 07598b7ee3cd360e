"""Benchmark (``make bench``, issue 28): a quiet served bench. ``bench sim serve`` with no
master at all for 10 s uses at most 0.5 s of CPU (5 % of a core): between requests its world
advances in batches to the wall clock and its threads sleep. Printed beside it: a Python
process that only sleeps, measured over the same 10 s (the floor)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

from tests.conftest import unique_multicast_group
from tests.processes import Child

REPO = Path(__file__).resolve().parents[2]
IDLE_S = 10.0
REQUIRED_CPU_S = 0.5


def _cpu_s(pid: int) -> float:
    """User + system CPU of a process so far (``/proc/PID/stat``)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def test_served_bench_idle_cpu(benchmark, tmp_path: Path) -> None:
    child = Child([sys.executable, "-m", "bench", "sim", "serve", "--json", "--link",
                   str(tmp_path / "rs485"), "--can-channel", unique_multicast_group()],
                  name="bench sim serve", cwd=REPO, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    figures: dict[str, float] = {}
    try:
        line = child.wait_for_line(lambda text: text.startswith("{"), 120.0,
                                   "no --json line saying where it serves")
        assert json.loads(line)["rs485_path"]

        def once() -> None:
            sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
            try:
                time.sleep(1.0)  # the sleeper's start-up is not idling
                before = _cpu_s(child.pid), _cpu_s(sleeper.pid)
                time.sleep(IDLE_S)
                after = _cpu_s(child.pid), _cpu_s(sleeper.pid)
            finally:
                sleeper.kill()
                sleeper.wait(timeout=30)
            figures["serve"], figures["floor"] = (b - a for a, b in zip(before, after,
                                                                         strict=True))

        benchmark.pedantic(once, rounds=1, iterations=1)
        assert child.process.poll() is None, "bench sim serve exited while idle"
    finally:
        child.stop()
    benchmark.extra_info.update({"serve_idle_cpu_s": figures["serve"], "idle_s": IDLE_S,
                                 "required_max_cpu_s": REQUIRED_CPU_S,
                                 "sleeping_process_cpu_s": figures["floor"]})
    text = (f"bench sim serve idle for {IDLE_S:g} s: {figures['serve']:.3f} s of CPU "
            f"({100 * figures['serve'] / IDLE_S:.1f} % of a core), allowed {REQUIRED_CPU_S:g} s; "
            f"a sleeping Python process in the same seconds: {figures['floor']:.3f} s")
    print(text)
    assert figures["serve"] <= REQUIRED_CPU_S, text
