"""What ``bench run`` refuses before anything moves (exit 3, one line naming the key)."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.backends.base import PollPlan, check_tick_rate
from bench.errors import ConfigError
from drivers.brake_monitor import BrakeMonitor
from drivers.load_controller import LoadController
from drivers.torque_sensor import TorqueSensor
from wire.timing import SerialTiming


def test_busiest_tick_is_sensor_read_setpoint_write_and_one_slow_read() -> None:
    timing = SerialTiming(115200)
    busiest, parts = PollPlan.standard().busiest_tick(timing)
    expected = (timing.transaction_time_s(TorqueSensor.READ_SIZE)
                + timing.transaction_time_s(LoadController.SETPOINT_SIZE)
                + max(timing.transaction_time_s(LoadController.STATUS_SIZE),
                      timing.transaction_time_s(BrakeMonitor.READ_SIZE)))
    assert busiest == pytest.approx(expected)
    assert busiest == pytest.approx(0.00888, abs=1e-5)  # 11-bit characters, 3.5-char gaps
    assert [name for name, _ in parts] == ["sensor read", "current setpoint write",
                                           "brake-monitor read"]
    assert check_tick_rate(100.0, 115200, 0.9) == pytest.approx(0.9 / expected)
    with pytest.raises(ConfigError, match="at most 101 Hz"):
        check_tick_rate(102.0, 115200, 0.9)


@pytest.mark.parametrize(
    ("override", "words"),
    [
        ("bench.tick_hz=200", ["--set bench.tick_hz=200: bench.tick_hz: 200 Hz is more than",
                               "8.88 ms at 115200 baud", "at most 101 Hz"]),
        ("rs485.baudrate=19200", ["bench.tick_hz: 100 Hz is more than", "at 19200 baud",
                                  "at most 17 Hz"]),
        ("rs485.turnaround_s=0.001", ["bench.tick_hz: 100 Hz is more than", "11.88 ms",
                                      "at most 76 Hz"]),
    ],
)
def test_a_loop_rate_the_bus_cannot_carry_is_refused(tmp_path: Path, run_cli, override: str,
                                                     words: list[str]) -> None:
    out = tmp_path / "run"
    result = run_cli("run", "step-load", "--out", str(out), "--set", override)
    assert result.exit_code == 3
    line = result.stderr.strip()
    assert line.startswith("bench: error: ") and "\n" not in line
    for word in words:
        assert word in line
    assert not out.exists()  # refused before the bench was touched


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("protocol.load_torque_nm=160",
         "--set protocol.load_torque_nm=160: protocol.load_torque_nm: load 160 Nm exceeds "
         "limits.max_torque_nm = 150 Nm"),
        ("protocol.speed_reference_rad_s=140",
         "protocol.speed_reference_rad_s: 140 rad/s exceeds limits.max_speed_rad_s = 130 rad/s"),
        ("protocol.name=ramp", "protocol.name: is 'ramp', but the command runs 'step-load'"),
        ("protocol.step_time_s=7", "protocol.step_time_s: 7 s is not before the end of the run"),
    ],
)
def test_preflight_refuses_setpoints_and_schedules(tmp_path: Path, run_cli, override: str,
                                                   message: str) -> None:
    result = run_cli("run", "step-load", "--out", str(tmp_path / "run"), "--set", override)
    assert result.exit_code == 3
    assert message in result.stderr


def test_an_existing_run_is_not_overwritten(tmp_path: Path, run_cli,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    import bench.session.bench_run as bench_run

    def no_start_up(*_args: object) -> None:
        raise AssertionError("the backend was started before --out was checked")

    monkeypatch.setattr(bench_run, "open_backend", no_start_up)
    out = tmp_path / "run"
    out.mkdir()
    (out / "run.mcap").write_bytes(b"")
    result = run_cli("run", "step-load", "--out", str(out))
    assert result.exit_code == 3 and "already holds a run.mcap" in result.stderr


def test_hardware_backend_without_its_bus_is_a_config_error(tmp_path: Path, run_cli,
                                                            repo: Path) -> None:
    config = repo / "configs" / "bench" / "hardware-example.toml"
    result = run_cli("run", "step-load", "--config", str(config), "--out", str(tmp_path / "r"),
                     "--dut", "SN-1", "--set", "can.interface=virtual",
                     "--set", "rs485.port=/nonexistent/tty")
    assert result.exit_code == 3
    assert "rs485.port: /nonexistent/tty: cannot open" in result.stderr
