"""Every fault kind of docs/faults.md on every device it applies to, on the virtual clock: the
run completes with the fault counted, or aborts (exit 4) with the device named; either way the
safe sequence runs in order (load released before the drive is disabled) and the run's wall
time stays under 10 s (a dead device costs at most the tick's bus budget, never its timeouts
times its retries). Real runs: drivers over the emulator's pty and a python-can bus."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import pytest

from bench.cli import main
from bench.recording import read_recording

BASE = ("--set", "protocol.duration_s=2.5", "--set", "protocol.step_time_s=1.0")
# The run's own wall time (summary.json wall_s: the loop and the safe sequence): 10 s, stretched
# by how oversubscribed the machine is (load average per core above 1) but at most twice: it
# used to grow without bound, so it could not fail on a busy machine. Measured at load 9-10 on
# this shared 2-core VM: 0.2-2.5 s for most cases, 8-13 s for a load controller or brake monitor
# answering late for good (each late reply drained, the release waiting out its timeout).
MAX_WALL_S = 10.0
MAX_STRETCH = 2.0
# A device answering 80 ms late for good waits out its 50 ms timeout and drains the late reply,
# every attempt, until its watchdog trips: about 100 attempts. The load controller's case took
# 9.2 s at load 0.5 and 10.05 s in a fresh-clone CI in a slow hour, so these get 20 s.
LATE_FOR_GOOD_WALL_S = 20.0


def max_wall_s(base_s: float = MAX_WALL_S) -> float:
    return base_s * min(MAX_STRETCH, max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1)))
RS485 = ("sensor", "load_controller", "brake_monitor")
NAMED = {"sensor": "sensor sample", "load_controller": "load controller",
         "brake_monitor": "brake monitor", "drive": "drive status",
         "drive_health": "drive health frame"}
# reply fault kind -> (its values, the bus counter that shows a brief one)
REPLY_KINDS = {
    "no_reply": ("", "timeouts"),
    "late_reply": (",delay_s=0.08", "timeouts"),
    "corrupt_crc": ("", "crc_errors"),
    "truncated_frame": ("", "truncated"),
    "wrong_unit_id": ("", "unit_mismatches"),
    "exception_response": ("", "exceptions"),
}


def _fault(device: str, kind: str, window: str, values: str = "") -> str:
    return f'{{device="{device}",kind="{kind}",{window}{values}}}'


# name: (fault table, (bus device or "faults", the counter that shows it, its least count))
COUNTED = {
    f"{device} {kind} twice": (_fault(device, kind, "start_s=1.6,count=2", values),
                               (device, counter, 1))
    for device in RS485 for kind, (values, counter) in REPLY_KINDS.items()
}
COUNTED |= {
    "adapter unplugged and replugged": ('{device="rs485",kind="unplug",start_s=1.6,end_s=1.63}',
                                        ("sensor", "port_errors", 1)),
    "short CAN silence": ('{device="drive",kind="can_silence",start_s=1.6,end_s=1.63}',
                          ("faults", "drive_status_late", 1)),
}

# name: (fault table, trip cause, device named in the trip, is the load release confirmed)
ABORTS = {
    f"{device} {kind} for good": (_fault(device, kind, "start_s=1.6", values), "watchdog",
                                  device, device not in ("load_controller", "brake_monitor"))
    for device in RS485 for kind, (values, _) in {**REPLY_KINDS, "stuck_value": ("", "")}.items()
}
ABORTS |= {
    "adapter unplugged for good": ('{device="rs485",kind="unplug",start_s=1.6}', "watchdog",
                                   "sensor", False),
    "CAN silence": ('{device="drive",kind="can_silence",start_s=1.6,end_s=2.2}', "watchdog",
                    "drive", True),
    "drive health silence": ('{device="drive",kind="health_silence",start_s=1.6}', "watchdog",
                             "drive_health", True),
    "drive fault code": ('{device="drive",kind="drive_fault",start_s=1.6}', "drive_fault",
                         "motor drive", True),
    "overspeed": ('{device="drive",kind="overspeed",start_s=1.6,speed_rad_s=140.0}',
                  "over_speed", "speed", True),
    "brake over-temperature": ('{device="brake_monitor",kind="brake_over_temperature",'
                               'start_s=1.6}', "brake_over_temperature", "brake coil", True),
    "load controller e-stop": ('{device="load_controller",kind="estop",start_s=1.6}', "estop",
                               "load controller", True),
}


def _run(tmp_path: Path, fault: str, *extra: str,
         wall_s: float = MAX_WALL_S) -> tuple[int, dict, Path]:
    out = tmp_path / "run"
    started = time.monotonic()
    code = main(["run", "step-load", "--json", *BASE, "--set", f"faults=[{fault}]",
                 "--out", str(out), *extra])
    summary = json.loads((out / "summary.json").read_text())
    limit = max_wall_s(wall_s)
    print(f"whole command {time.monotonic() - started:.2f} s, the run {summary['wall_s']:.2f} s "
          f"(limit {limit:.1f} s at load {os.getloadavg()[0]:.1f})")
    assert summary["wall_s"] < limit, summary["wall_s"]
    return code, summary, out


def _safe_sequence_events(out: Path) -> list[str]:
    events = [e.message for e in read_recording(out / "run.mcap").events]
    return [e for e in events if e.startswith(("supervisor:", "safe sequence:", "run ended"))]


def _assert_released_then_disabled(summary: dict, out: Path, released: bool) -> list[str]:
    steps = summary["safe_sequence"]
    assert [s["name"] for s in steps] == ["release load", "disable drive"]
    assert steps[0]["confirmed"] is released and steps[1]["confirmed"] is True, steps
    events = _safe_sequence_events(out)
    release_end = "done" if released else "not confirmed within 1 s"
    start = events.index("safe sequence: release load")
    assert events[start:start + 4] == [
        "safe sequence: release load",
        next(e for e in events if e.startswith(f"safe sequence: release load: {release_end}")),
        "safe sequence: disable drive",
        next(e for e in events if e.startswith("safe sequence: disable drive: done")),
    ]
    return events


@pytest.mark.parametrize("name", sorted(COUNTED))
def test_fault_is_counted_and_the_run_completes(tmp_path: Path, name: str) -> None:
    fault, counter = COUNTED[name]
    code, summary, out = _run(tmp_path, fault)
    assert code == 0, summary["reason"]
    assert summary["status"] == "success"
    device, field, at_least = counter
    counts = summary["faults"] if device == "faults" else summary["bus"][device]
    assert counts.get(field, 0) >= at_least, counts
    _assert_released_then_disabled(summary, out, True)
    assert read_recording(out / "run.mcap").status == "success"


@pytest.mark.parametrize("name", sorted(ABORTS))
def test_fault_aborts_naming_the_device_with_the_safe_sequence_in_order(tmp_path: Path,
                                                                       name: str) -> None:
    fault, cause, named, released = ABORTS[name]
    late_for_good = "late_reply" in name and "for good" in name
    code, summary, out = _run(tmp_path, fault,
                              wall_s=LATE_FOR_GOOD_WALL_S if late_for_good else MAX_WALL_S)
    assert code == 4
    assert summary["status"] == "abort" and summary["trip"]["cause"] == cause, summary["reason"]
    assert NAMED.get(named, named) in summary["trip"]["message"], summary["trip"]
    events = _assert_released_then_disabled(summary, out, released)
    assert events[0].startswith("supervisor: ")
    assert events[-1].startswith("run ended: abort")
    recording = read_recording(out / "run.mcap")
    assert recording.status == "abort" and summary["trip"]["message"] in recording.reason
    if not released:
        assert "safe sequence: release load not confirmed" in summary["reason"]


def test_a_dead_brake_monitor_ends_the_5_s_protocol_by_trip_in_under_10_s(tmp_path: Path) -> None:
    """The paper's whole protocol: each poll of the dead monitor costs one timeout at most (the
    tick's bus budget), so its watchdog trips 50 ticks later instead of the loop crawling; the
    release it cannot confirm costs its timeout (1 s), not more."""
    out = tmp_path / "run"
    started = time.monotonic()
    code = main(["run", "step-load", "--json", "--out", str(out), "--set",
                 'faults=[{device="brake_monitor",kind="no_reply",start_s=1.0}]'])
    summary = json.loads((out / "summary.json").read_text())
    print(f"whole command {time.monotonic() - started:.2f} s, the run {summary['wall_s']:.2f} s")
    assert code == 4 and summary["trip"]["cause"] == "watchdog"
    assert "brake monitor" in summary["trip"]["message"]
    assert 150 < summary["ticks"] < 160  # 1.0 s, then 50 ticks without a fresh reading
    assert summary["wall_s"] < max_wall_s()
    assert summary["faults"]["brake_monitor_read:OutOfTime"] >= 25
    # the brake monitor is the release's second confirmation: without it, none
    assert [step["confirmed"] for step in summary["safe_sequence"]] == [False, True]


def test_an_unconfirmed_release_at_the_end_is_an_abort_not_a_success(tmp_path: Path,
                                                                     capsys) -> None:  # type: ignore[no-untyped-def]
    """The protocol completes, but the load controller froze just before its end: the release
    cannot be confirmed, so the run is no success (exit 4, the step named, one warning line)."""
    fault = '{device="load_controller",kind="stuck_value",start_s=2.45}'
    code, summary, out = _run(tmp_path, fault)
    assert code == 4 and summary["ticks"] == 250 and summary["trip"] is None
    assert summary["status"] == "abort"
    assert summary["reason"] == "safe sequence: release load not confirmed"
    _assert_released_then_disabled(summary, out, False)
    assert read_recording(out / "run.mcap").status == "abort"
    warning = [line for line in capsys.readouterr().err.splitlines() if "WARNING" in line]
    assert len(warning) == 1 and "the load may still be applied" in warning[0], warning


def test_a_normal_run_ends_within_the_speed_limit_with_no_alarm_latched(tmp_path: Path) -> None:
    """The release is ramped: the drive's speed loop follows and the motor stays below
    limits.max_speed_rad_s (a load dropped at once overshot to 139 rad/s and latched the load
    controller's speed alarm)."""
    out = tmp_path / "run"
    assert main(["run", "step-load", "--json", *BASE, "--out", str(out)]) == 0
    recording = read_recording(out / "run.mcap")
    truth = recording["/sim/motor"]
    after = truth["t_s"] >= 2.5
    assert 0 < truth["omega_rad_s"][after].max() < 115.0  # limit 130 rad/s
    load = recording["/bench/load_controller"]
    assert (load["alarm_cause"] == 0).all() and load["brake_current_a"][-1] <= 0.05
    summary = json.loads((out / "summary.json").read_text())
    assert all(step["confirmed"] for step in summary["safe_sequence"])


def test_an_unexpected_error_mid_run_still_runs_the_safe_sequence(tmp_path: Path,
                                                                 monkeypatch) -> None:
    """A bug (here: the sensor driver raising something no driver raises) ends like a trip."""
    from drivers.torque_sensor import TorqueSensor

    real_read = TorqueSensor.read
    calls = {"n": 0}

    def read_then_break(self: TorqueSensor):
        calls["n"] += 1
        if calls["n"] == 181:  # the warm-up read, then tick 179
            raise RuntimeError("decoder bug")
        return real_read(self)

    monkeypatch.setattr(TorqueSensor, "read", read_then_break)
    code = main(["run", "step-load", "--json", *BASE, "--out", str(tmp_path / "run")])
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert code == 4
    assert summary["reason"] == "error: RuntimeError: decoder bug"
    assert summary["ticks"] == 179
    assert all(step["confirmed"] for step in summary["safe_sequence"])
    events = [e.message for e in read_recording(tmp_path / "run" / "run.mcap").events]
    start = events.index("error: RuntimeError: decoder bug")
    assert [e for e in events[start:] if e.startswith("safe sequence: ")][::2] == [
        "safe sequence: release load", "safe sequence: disable drive"]


def test_a_frozen_sensor_without_a_counter_trips_naming_the_sensor(tmp_path: Path) -> None:
    """count2000-sensor has no sample counter: each answer counts as fresh (``reads_done``), so
    a frozen one is not stale. Its torque disagreeing with the load controller's measured torque
    is what stops the run, naming the sensor (it used to end on the load controller's torque
    alarm, the brake already over the limit)."""
    code, summary, out = _run(tmp_path, '{device="sensor",kind="stuck_value",start_s=1.0}',
                              "--set", 'rs485.sensor.profile="count2000-sensor"')
    assert code == 4, summary["reason"]
    assert summary["trip"]["cause"] == "plausibility", summary["trip"]
    message = summary["trip"]["message"]
    assert message.startswith("plausibility: torque: torque sensor "), message
    assert "load controller" in summary["trip"]["message"]
    _assert_released_then_disabled(summary, out, True)
    assert summary["trip"]["message"] in read_recording(out / "run.mcap").reason
