"""A frozen host on the hardware backend (real processes: ``bench run`` against ``bench sim
serve``, at the shipped limits): ``bench run`` stopped by SIGSTOP for 1.5 s in the loaded part of
the protocol. The served load controller, left without commands, releases its brake by its own
communications watchdog (``host_timeout``, set at the start of the run) while the host is frozen;
on waking, the run trips on the lateness limit, naming the stall, not on whatever its stale
readings say."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bench.recording import read_recording
from tests.conftest import unique_multicast_group
from tests.processes import Child
from tests.served_bench import REPO, START_TIMEOUT_S, hardware_config
from tests.starved import (
    raise_if_starved,
    until_not_starved,
    wait_for_bench_time_unless_starved,
)
from wire.registers import AlarmCause

pytestmark = pytest.mark.timeout(400)  # two processes; this VM is shared
STALL_S = 1.5


def test_a_frozen_host_trips_on_lateness_and_the_load_controller_frees_itself(
        tmp_path: Path) -> None:
    """A trip on a host stall shorter than the freeze is the machine's, before the freeze: that
    attempt is tried again (``tests.starved``)."""
    out, summary = until_not_starved(lambda attempt: _frozen_run(tmp_path / f"a{attempt}"))
    assert summary["trip"]["cause"] == "host_stall", summary["trip"]
    late = _lateness(summary)
    assert STALL_S - 0.1 <= late < STALL_S + 3.0, summary["trip"]
    assert summary["status"] == "abort"
    recording = read_recording(out / "run.mcap")
    assert summary["trip"]["message"] in recording.reason
    events = [e.message for e in recording.events]
    assert "load controller watchdog: free-run after 0.5 s without a command" in events
    # the first status read after the stall: the controller released its brake by itself
    load = recording["/bench/load_controller"]
    stop_t = summary["ticks"] / 100.0
    before = load["t_s"] < stop_t - 0.05
    after = load["t_s"] >= stop_t
    assert load["brake_current_a"][before][-1] > 0.5  # loaded (about 0.9 A for 100 Nm)
    first_after = int(np.flatnonzero(after)[0])
    assert load["alarm_cause"][first_after] == int(AlarmCause.HOST_TIMEOUT), load["alarm_cause"]
    assert load["brake_current_a"][first_after] <= 0.05
    assert all(step["confirmed"] for step in summary["safe_sequence"]), summary["safe_sequence"]


def _lateness(summary: dict[str, Any]) -> float:
    """The lateness (s) a host-stall trip's message names."""
    return float(summary["trip"]["message"].split("checked ")[1].split(" s")[0])


def _frozen_run(where: Path) -> tuple[Path, dict[str, Any]]:
    """A run against its own served bench, frozen for ``STALL_S`` a second into the load: its
    output directory and summary; :class:`Starved` if a shorter stall tripped it."""
    where.mkdir()
    group = unique_multicast_group()
    link = where / "rs485"
    served = Child([sys.executable, "-m", "bench", "sim", "serve", "--link", str(link),
                    "--can-channel", group],  # the drive's shipped heartbeat timeout too
                   name="bench sim serve", cwd=REPO, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        served.wait_for_line(lambda line: line.startswith("Serving the simulated bench"),
                             START_TIMEOUT_S, "no line saying it serves")
        config = hardware_config(where, link, group, shipped=True)
        out = where / "run"
        run = subprocess.Popen(
            [sys.executable, "-m", "bench", "run", "step-load", "--config", str(config),
             "--out", str(out), "--json", "--set", "protocol.duration_s=4.0",
             "--set", "protocol.step_time_s=0.5"],
            cwd=where, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            wait_for_bench_time_unless_starved(out, run, 1.5)  # a second into the load
            os.kill(run.pid, signal.SIGSTOP)
            time.sleep(STALL_S)
            os.kill(run.pid, signal.SIGCONT)
            _, stderr = run.communicate(timeout=120)
        finally:
            if run.poll() is None:
                run.kill()
                run.wait(timeout=10)
    finally:
        served.stop()
    summary = json.loads((out / "summary.json").read_text())
    assert run.returncode == 4, (summary["reason"], stderr)
    if summary["trip"]["cause"] == "host_stall" and _lateness(summary) < STALL_S - 0.1:
        raise_if_starved(summary)
    return out, summary
