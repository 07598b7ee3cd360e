"""Signals in the middle of a real-time run (a real ``bench run`` process): SIGINT and SIGTERM
end in the safe sequence and exit 4; a second Ctrl-C does not skip it; SIGKILL leaves a
recording our reader recovers."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from bench.recording import RecoveredRecordingWarning, read_recording

# Generous watchdog, lateness limit, drive heartbeat timeout and plausibility window: these tests
# are about signals, not about a busy shared machine whose host stalls (50-250 ms on this VM)
# starve the loop or the world's thread (a 251 ms tick once exceeded the drive's 0.2 s heartbeat:
# "motor drive fault code 1"; at load 6 the sensor and the load controller, read on either side
# of a stall during the load step, were 42 Nm apart for 0.06 s: "plausibility: torque").
ARGS = ("run", "step-load", "--realtime", "--set", "limits.watchdog_ticks=50",
        "--set", "can.heartbeat_timeout_s=2.0", "--set", "limits.max_lateness_s=2.0",
        "--set", "limits.disagreement_s=1.0")
START_TIMEOUT_S = 60.0


def _start(tmp_path: Path) -> tuple[subprocess.Popen[str], Path]:
    out = tmp_path / "run"
    process = subprocess.Popen(
        [sys.executable, "-m", "bench", *ARGS, "--out", str(out)],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "COLUMNS": "200"},
    )
    return process, out


def _wait_until_running(process: subprocess.Popen[str], out: Path, bench_s: float) -> None:
    """Until the recording holds more than ``bench_s`` of the run (or the process ended)."""
    deadline = time.monotonic() + START_TIMEOUT_S
    mcap = out / "run.mcap"
    while time.monotonic() < deadline and process.poll() is None:
        if mcap.exists() and mcap.stat().st_size > 0:
            try:
                recording = read_recording(mcap, warn=False)
            except Exception:  # mid-write: try again
                recording = None
            if recording is not None and "/bench/loop" in recording and \
                    recording["/bench/loop"]["t_s"].size and \
                    recording["/bench/loop"]["t_s"][-1] >= bench_s:
                return
        time.sleep(0.05)
    raise AssertionError(f"run did not reach {bench_s} s: {process.poll()} "
                         f"{process.stderr.read() if process.stderr else ''}")


def _events(out: Path) -> list[str]:
    return [e.message for e in read_recording(out / "run.mcap").events]


def _assert_safe_sequence_in_order(events: list[str]) -> None:
    wanted = ["e-stop: ", "safe sequence: release load", "safe sequence: release load: done",
              "safe sequence: disable drive", "safe sequence: disable drive: done",
              "run ended: abort"]
    positions = [next(i for i, e in enumerate(events) if e.startswith(w)) for w in wanted]
    assert positions == sorted(positions), events


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_signal_mid_run_releases_load_then_disables_drive(tmp_path: Path, signum: int) -> None:
    process, out = _start(tmp_path)
    _wait_until_running(process, out, 1.0)
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    name = signal.Signals(signum).name
    assert process.returncode == 4, stderr
    assert f"run aborted: e-stop: {name}" in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "abort" and summary["trip"]["cause"] == "estop", summary
    assert 100 <= summary["ticks"] < 500, summary  # in the middle of the 5 s run
    assert all(step["confirmed"] for step in summary["safe_sequence"]), summary
    _assert_safe_sequence_in_order(_events(out))
    assert read_recording(out / "run.mcap").status == "abort"


def test_second_ctrl_c_does_not_skip_the_safe_sequence(tmp_path: Path) -> None:
    process, out = _start(tmp_path)
    _wait_until_running(process, out, 2.0)  # loaded: releasing the brake takes a while
    process.send_signal(signal.SIGINT)
    time.sleep(0.01)  # the second one while the loop stops or the safe sequence runs
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 4, stderr
    events = _events(out)
    _assert_safe_sequence_in_order(events)
    again = [e for e in events if e.startswith("SIGINT again (")]
    assert again and again[-1].endswith("): the safe sequence is not skipped"), events
    summary = json.loads((out / "summary.json").read_text())
    assert all(step["confirmed"] for step in summary["safe_sequence"])


def test_signals_back_to_back_are_counted_and_reported_from_the_loop(tmp_path: Path) -> None:
    """SIGINT then SIGTERM at once (two kinds, so the kernel cannot merge them): the handler
    only counts; the loop writes the e-stop and the "again" event, then the safe sequence. Sent
    back to back to a process of several threads, they may be taken in either order (each goes
    to whichever thread can take it first: once, in CI, SIGTERM was first), so the first one
    taken is the e-stop and the other the second."""
    process, out = _start(tmp_path)
    _wait_until_running(process, out, 2.0)
    process.send_signal(signal.SIGINT)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 4, stderr
    first = "SIGINT" if "run aborted: e-stop: SIGINT" in stderr else "SIGTERM"
    assert f"run aborted: e-stop: {first}" in stderr, stderr
    second = {"SIGINT": "SIGTERM", "SIGTERM": "SIGINT"}[first]
    events = _events(out)
    _assert_safe_sequence_in_order(events)
    assert f"{second} again (2): the safe sequence is not skipped" in events, events
    summary = json.loads((out / "summary.json").read_text())
    assert all(step["confirmed"] for step in summary["safe_sequence"]), summary


def test_sigkill_leaves_a_recoverable_recording(tmp_path: Path) -> None:
    process, out = _start(tmp_path)
    _wait_until_running(process, out, 2.0)
    process.kill()
    process.communicate(timeout=30)
    assert process.returncode == -signal.SIGKILL
    assert not (out / "summary.json").exists()
    with pytest.warns(RecoveredRecordingWarning):
        recording = read_recording(out / "run.mcap")
    assert recording.recovered and recording.status == "incomplete"
    t = recording["/bench/sensor"]["t_s"]
    assert t[-1] >= 1.0  # at most the last second lost: the run had reached 2 s
    assert np.all(np.diff(t) > 0)
    assert recording["/bench/control"]["load_reference_nm"].max() == 100.0  # past the step
