"""The hardware backend end to end: ``bench run step-load`` with ``backend = "hardware"`` on the
RS485 pty and the udp_multicast CAN group of a ``bench sim serve`` in another process, as on a
real bench (nothing simulated in the run's own process): two runs in a row both succeed (the
first leaves no alarm latched), a wrong CAN channel is a pre-flight error (exit 3), a latched
alarm refuses the run until ``bench reset`` (or ``limits.clear_alarms_at_start``) clears it."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from bench.recording import read_recording
from tests.processes import Child
from tests.served_bench import (
    EXAMPLE,
    HEARTBEAT,
    NOT_ABOUT_TIMING_LATENESS_S,
    REPO,
    START_TIMEOUT_S,
    hardware_config,
    serve,
)
from tests.starved import raise_if_run_starved, until_not_starved

pytestmark = pytest.mark.timeout(400)  # several processes each; this VM is shared


class Served:
    """A ``bench sim serve`` process on ``link`` (its RS485 pty) and a multicast ``group``."""

    def __init__(self, link: Path, group: str) -> None:
        self.link, self.group = link, group
        self.child = Child(
            [sys.executable, "-m", "bench", "sim", "serve", "--link", str(link),
             "--can-channel", group, *HEARTBEAT],
            name="bench sim serve", cwd=REPO, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.child.wait_for_line(lambda line: line.startswith("Serving the simulated bench"),
                                 START_TIMEOUT_S, "no line saying it serves")

    def stop(self) -> str:
        """Stop it as Ctrl-C would (SIGTERM); its last words (the counts it served)."""
        return self.child.stop()


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[Path, str]]:
    with serve(tmp_path) as where:
        yield where


def _bench(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bench", *args], cwd=tmp_path,
                          capture_output=True, text=True, timeout=90)


def _run(tmp_path: Path, config: Path, out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return _bench(tmp_path, "run", "step-load", "--config", str(config), "--out", str(out),
                  "--json", "--set", "protocol.duration_s=2.5", "--set", "protocol.step_time_s=1.0",
                  *extra)


def test_two_step_load_runs_in_a_row_on_the_hardware_backend(tmp_path: Path) -> None:
    """At the shipped limits (the drive's 0.2 s heartbeat timeout, watchdog 5 ticks) but for
    the lateness limit (``NOT_ABOUT_TIMING_LATENESS_S``: the subject is an alarm left latched,
    the host stall has its own test); a run the machine starved even so is tried again
    (``tests.starved``)."""

    def two_runs(attempt: int) -> None:
        where = tmp_path / f"attempt{attempt}"
        where.mkdir()
        with serve(where, shipped=True) as (link, group):
            config = hardware_config(where, link, group, shipped=True,
                                     max_lateness_s=NOT_ABOUT_TIMING_LATENESS_S)
            for out in (where / "run1", where / "run2"):
                done = _run(where, config, out)
                if done.returncode == 4:
                    raise_if_run_starved(out)
                assert done.returncode == 0, done.stderr  # the first left no alarm latched
                _assert_a_hardware_run(out)

    until_not_starved(two_runs)


def _assert_a_hardware_run(out: Path) -> None:
    summary = json.loads((out / "summary.json").read_text())
    assert summary["backend"] == "hardware" and summary["clock"] == "realtime", summary
    assert summary["status"] == "success", summary["reason"]
    assert summary["ticks"] == 250, summary
    assert [s["name"] for s in summary["safe_sequence"]] == ["release load", "disable drive"]
    assert all(step["confirmed"] for step in summary["safe_sequence"]), summary
    assert summary["bus"]["sensor"]["transactions"] >= 250
    recording = read_recording(out / "run.mcap")
    assert recording.status == summary["status"] and not recording.recovered
    assert "/sim/motor" not in recording  # nothing simulated in the run's process
    assert recording["/bench/sensor"]["t_s"].size >= 125, summary["faults"]
    assert recording["/bench/motor"]["t_s"].size >= 125


def test_a_wrong_can_channel_is_a_preflight_error(tmp_path: Path,
                                                  served: tuple[Path, str]) -> None:
    link, group = served
    config = hardware_config(tmp_path, link, group)
    done = _run(tmp_path, config, tmp_path / "run", "--set", "can.first_status_timeout_s=0.5",
                "--set", 'can.interface="virtual"', "--set", 'can.channel="no-drive-here"')
    assert done.returncode == 3, done.stderr
    line = done.stderr.strip().splitlines()[-1]
    assert "can.channel" in line and "no DRIVE_STATUS frame" in line and "0.5 s" in line, line
    assert not (tmp_path / "run" / "run.mcap").exists()  # refused before anything moved


# The served bench starts with a latched load-controller alarm (its e-stop input was active for
# its first 0.2 s) and a latched drive fault (overcurrent in the same window).
LATCHED = ("--set", 'faults=[{device="load_controller",kind="estop",start_s=0.0,end_s=0.2},'
           '{device="drive",kind="drive_fault",start_s=0.0,end_s=0.2}]')


def test_a_latched_alarm_refuses_the_run_until_bench_reset_clears_it(tmp_path: Path) -> None:
    with serve(tmp_path, *LATCHED) as (link, group):
        time.sleep(0.5)  # the fault windows have closed; what they latched stays
        config = hardware_config(tmp_path, link, group)
        refused = _run(tmp_path, config, tmp_path / "refused")
        assert refused.returncode == 4, refused.stderr
        line = refused.stderr.strip().splitlines()[-1]
        assert "load_controller (unit 2)" in line and "alarm latched (estop)" in line, line
        assert "fault latched (code 2, Overcurrent)" in line, line
        assert "bench reset --config hardware.toml" in line, line  # as typed (cwd: tmp_path)
        reset = _bench(tmp_path, "reset", "--config", str(config))
        assert reset.returncode == 0, reset.stderr
        assert "clearing: load_controller" in reset.stdout and "cleared" in reset.stdout
        again = _bench(tmp_path, "reset", "--config", str(config))
        assert again.returncode == 0 and "nothing latched" in again.stdout, again.stdout
        done = _run(tmp_path, config, tmp_path / "run")
        assert done.returncode == 0, done.stderr
        _assert_a_hardware_run(tmp_path / "run")


def test_clear_alarms_at_start_clears_them_and_says_so(tmp_path: Path) -> None:
    with serve(tmp_path, *LATCHED) as (link, group):
        time.sleep(0.5)
        config = hardware_config(tmp_path, link, group)
        done = _run(tmp_path, config, tmp_path / "run", "--set",
                    "limits.clear_alarms_at_start=true")
        assert done.returncode == 0, done.stderr
        assert "clearing: load_controller (unit 2)" in done.stderr, done.stderr
        _assert_a_hardware_run(tmp_path / "run")
        metadata = read_recording(tmp_path / "run" / "run.mcap").run
        assert metadata is not None and "estop" in metadata.extra["cleared_at_start"]


def test_two_served_benches_on_different_groups_do_not_cross_talk(
        tmp_path: Path, multicast_group: Callable[..., str]) -> None:
    """Two ``bench sim serve`` on one host (same node id, different groups) and a run against
    each at the same time, at different speeds: each drive hears only its own host's commands
    and each host only its own drive (Linux would otherwise deliver both groups to both)."""
    speeds = (100.0, 60.0)
    benches, runs = [], []
    try:
        for n in range(2):
            benches.append(Served(tmp_path / f"rs485-{n}", multicast_group()))
        for n, (bench, speed) in enumerate(zip(benches, speeds, strict=True)):
            (tmp_path / f"bench-{n}").mkdir()
            config = hardware_config(tmp_path / f"bench-{n}", bench.link, bench.group)
            runs.append(subprocess.Popen(
                [sys.executable, "-m", "bench", "run", "hold", "--config", str(config),
                 "--out", str(tmp_path / f"run-{n}"), "--json",
                 "--set", "protocol.duration_s=2.0", "--set", "protocol.load_torque_nm=0",
                 "--set", f"protocol.speed_reference_rad_s={speed}"],
                cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
        done = [run.communicate(timeout=90) for run in runs]
    finally:
        for run in runs:
            if run.poll() is None:
                run.kill()
                run.wait(timeout=10)
        last_words = [bench.stop() for bench in benches]
    for n, ((_, err), speed) in enumerate(zip(done, speeds, strict=True)):
        summary = json.loads((tmp_path / f"run-{n}" / "summary.json").read_text())
        # the whole protocol ran and stopped safely, on its own bench (a hold at 0 Nm cannot
        # pass its torque acceptance: the status is not the point here, the speed is)
        assert summary["trip"] is None and summary["ticks"] == 200, (summary["reason"], err)
        assert all(step["confirmed"] for step in summary["safe_sequence"]), summary
        assert summary["status"] == "fail" and summary["reason"].startswith(
            "acceptance failed: held_torque_mean"), (summary["reason"], err)
        served = re.search(r"CAN commands (\d+)", last_words[n])
        assert served is not None, last_words[n]
        sent = summary["bus"]["can"]["commands_sent"]
        assert 0 < int(served.group(1)) <= sent, (last_words[n], summary["bus"]["can"])
        motor = read_recording(tmp_path / f"run-{n}" / "run.mcap")["/bench/motor"]
        settled = motor["speed_rad_s"][motor["t_s"] >= 1.0]
        assert settled.size and abs(settled - speed).max() < 0.1 * speed, (speed, settled)


def _example(overrides: dict[str, object]):  # type: ignore[no-untyped-def]
    from bench.config import load_config

    return load_config(EXAMPLE, overrides=[f"{k}={v}" for k, v in overrides.items()]).config


@pytest.fixture
def opened_buses(monkeypatch: pytest.MonkeyPatch) -> list:  # type: ignore[type-arg]
    """Every CAN bus the hardware backend opens (a python-can ``virtual`` bus)."""
    import can

    from bench.backends import hardware

    buses: list[can.BusABC] = []

    def open_virtual(interface: str, channel: str, **_options: object) -> can.BusABC:
        buses.append(can.Bus(interface="virtual", channel=f"hw-test-{os.getpid()}"))
        return buses[-1]

    monkeypatch.setattr(hardware, "open_can_bus", open_virtual)
    return buses


def test_a_missing_serial_port_is_blamed_on_rs485_port(tmp_path: Path, opened_buses) -> None:
    from bench.backends.hardware import HardwareBackend
    from bench.errors import ConfigError

    config = _example({"rs485.port": f'"{tmp_path / "no-such-tty"}"'})
    with pytest.raises(ConfigError) as error:
        HardwareBackend(config, "hardware.toml")
    assert error.value.key == "rs485.port", error.value
    assert "no-such-tty" in str(error.value)
    assert [bus._is_shutdown for bus in opened_buses] == [True]  # the bus is closed again


def test_the_bus_is_closed_when_the_instruments_cannot_be_built(
        monkeypatch: pytest.MonkeyPatch, opened_buses) -> None:
    from bench.backends import hardware

    def fail(*_args: object, **_kwargs: object) -> None:
        raise OSError("no DBC")

    monkeypatch.setattr(hardware.Instruments, "open", fail)
    with pytest.raises(OSError, match="no DBC"):
        hardware.HardwareBackend(_example({}), "hardware.toml")
    assert [bus._is_shutdown for bus in opened_buses] == [True]


def test_a_silent_line_names_the_device_and_its_port_once(opened_buses) -> None:
    import tty

    from bench.backends.hardware import HardwareBackend
    from bench.errors import ConfigError

    master, slave = os.openpty()
    tty.setraw(master)
    port = os.ttyname(slave)
    try:
        config = _example({"rs485.port": f'"{port}"', "rs485.timeout_s": 0.02,
                           "rs485.retries": 0})
        with pytest.raises(ConfigError) as error:
            HardwareBackend(config, "hardware.toml")
    finally:
        os.close(master)
        os.close(slave)
    assert error.value.key == "rs485.units.sensor"
    message = str(error.value)
    assert "no reply" in message and message.count(port) == 1, message
    assert [bus._is_shutdown for bus in opened_buses] == [True]
