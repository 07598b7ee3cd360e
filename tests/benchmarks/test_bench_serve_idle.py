"""Benchmarks (``make bench``, issue 28): a quiet served bench. ``bench sim serve`` with no
master at all for 10 s uses at most 0.5 s of CPU (5 % of a core): between requests its world
advances in batches to the wall clock and its threads sleep. Printed beside it: a Python
process that only sleeps, measured over the same 10 s (the floor). While it serves a whole
``bench run step-load`` of the hardware backend (its 2 kHz sensor samples on their own line,
as the sim preset has them), it uses at most 25 % of a core over the run's wall time."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

from mcap.reader import make_reader

from tests.conftest import unique_multicast_group
from tests.processes import Child
from tests.served_bench import ServedProcess, hardware_config, with_own_sample_line

REPO = Path(__file__).resolve().parents[2]
IDLE_S = 10.0
REQUIRED_CPU_S = 0.5
REQUIRED_SERVING_SHARE = 0.25  # of a core, while serving a run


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


def _loop_span_s(mcap_path: Path) -> tuple[float, float]:
    """The first and last ``/bench/loop`` message's log time (Unix s), by the mcap reader."""
    with mcap_path.open("rb") as f:
        times = [message.log_time for _, channel, message in make_reader(f).iter_messages(
            topics=["/bench/loop"])]
    return min(times) / 1e9, max(times) / 1e9


def test_served_bench_cpu_while_serving_a_run(benchmark, tmp_path: Path) -> None:
    """The served child's CPU while a hardware-backend run's loop talks to it (the 5 s protocol,
    from its first tick to its last: the recording's ``/bench/loop`` times), as a share of that
    wall time; the child's CPU sampled every 50 ms beside the run."""
    served = ServedProcess(tmp_path / "rs485")
    figures: dict[str, float] = {}
    samples: list[tuple[float, float]] = []  # (Unix time, the child's CPU so far)
    try:
        served.ready()
        config = with_own_sample_line(hardware_config(tmp_path, served.link, served.group),
                                      served.link)
        pid = served.child.pid
        out = tmp_path / "run"

        def once() -> None:
            run = subprocess.Popen(
                [sys.executable, "-m", "bench", "run", "step-load", "--config", str(config),
                 "--out", str(out), "--json"], cwd=tmp_path, stdout=subprocess.PIPE,
                stderr=subprocess.PIPE, text=True)
            while run.poll() is None:
                samples.append((time.time(), _cpu_s(pid)))
                time.sleep(0.05)
            _, stderr = run.communicate(timeout=60)
            assert run.returncode == 0, stderr
            figures["ticks"] = json.loads((out / "summary.json").read_text())["ticks"]

        benchmark.pedantic(once, rounds=1, iterations=1)
        assert served.child.process.poll() is None, "bench sim serve exited while serving"
    finally:
        served.child.stop()
    first, last = _loop_span_s(out / "run.mcap")
    during = [(t, cpu) for t, cpu in samples if first <= t <= last]
    assert len(during) >= 20, f"{len(during)} CPU samples within the run's loop"
    (t0, cpu0), (t1, cpu1) = during[0], during[-1]
    share = (cpu1 - cpu0) / (t1 - t0)
    benchmark.extra_info.update({"serving_cpu_s": cpu1 - cpu0, "serving_wall_s": t1 - t0,
                                 "share_of_a_core": share,
                                 "required_max_share": REQUIRED_SERVING_SHARE})
    text = (f"bench sim serve while a hardware-backend bench run step-load's loop talks to it "
            f"({figures['ticks']:g} ticks): {cpu1 - cpu0:.3f} s of CPU in {t1 - t0:.2f} s, "
            f"{100 * share:.1f} % of a core, allowed {100 * REQUIRED_SERVING_SHARE:g} %")
    print(text)
    assert figures["ticks"] == 500, text
    assert share <= REQUIRED_SERVING_SHARE, text
