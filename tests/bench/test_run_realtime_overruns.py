"""Overruns of the simulated world in real time (it fell behind the wall clock and skipped
ahead) reach the run's summary and recording; a virtual-clock run has none to report."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from bench.recording import read_recording
from bench.session.bench_run import execute
from sim.emulators.instruments import SensorEmulator

pytestmark = pytest.mark.timeout(120)
# A stalled world must not trip the run: the test is about reporting the overrun.
# (The stall may come from the sensor's sample line's thread, so every instrument's freshness
# limit is stretched, not only the sensor's.)
PATIENT = ("limits.watchdog_ticks=200", "limits.load_controller_stale_ticks=200",
           "limits.brake_monitor_stale_ticks=200", "can.heartbeat_timeout_s=2.0",
           "limits.drive_health_stale_s=5.0", "limits.drive_heartbeat_stale_s=5.0",
           "protocol.duration_s=2.0", "protocol.step_time_s=0.5", "limits.max_lateness_s=5.0")


def test_an_overrun_reaches_the_summary_and_the_recording(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    image = SensorEmulator.image
    stalled = threading.Event()

    def stalling_image(self: SensorEmulator, world: Any) -> dict[int, int]:
        if world.time_s >= 1.0 and not stalled.is_set():
            stalled.set()
            time.sleep(0.5)  # with world.lock held (the line answers under it): the world waits
        return image(self, world)

    monkeypatch.setattr(SensorEmulator, "image", stalling_image)
    result, run_dir = execute("step-load", overrides=PATIENT, out=tmp_path / "run",
                              realtime=True)
    assert stalled.is_set()
    summary = json.loads((run_dir / "summary.json").read_text())
    world = summary["realtime_world"]
    assert world["overruns"] >= 1 and world["skipped_s"] >= 0.25, world
    assert world["max_lag_s"] >= 0.25, world
    overruns = read_recording(run_dir / "run.mcap")["/sim/realtime"]
    assert overruns["overruns"][0] >= 1 and overruns["skipped_s"][0] >= 0.25
    assert overruns["t_s"][0] >= 1.0  # when it happened, in bench time
    assert overruns["overruns"][-1] <= world["overruns"]
    assert result.status == "success", result.reason


def test_a_virtual_clock_run_reports_no_realtime_world(tmp_path: Path) -> None:
    _, run_dir = execute("step-load", overrides=("protocol.duration_s=0.5",
                                                 "protocol.step_time_s=0.2"),
                         out=tmp_path / "run")
    assert json.loads((run_dir / "summary.json").read_text())["realtime_world"] is None
    assert "/sim/realtime" not in read_recording(run_dir / "run.mcap")
