"""``bench doctor``: one line per check, exit 1 on a failure, 3 for a bad config; against the
simulated bench in process and a hardware config on ``bench sim serve`` in another process."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from bench.cli import main
from bench.doctor import lateness_status
from tests.served_bench import serve

pytestmark = pytest.mark.timeout(120)
REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "configs" / "bench" / "hardware-example.toml"


def hardware_config(tmp_path: Path, port: Path, can_lines: str) -> Path:
    text = EXAMPLE.read_text()
    for old, new in {'"../motor/hub72v.toml"': f'"{REPO / "configs/motor/hub72v.toml"}"',
                     '"../vehicle/paper.toml"': f'"{REPO / "configs/vehicle/paper.toml"}"',
                     'port = "/dev/ttyUSB0"': f'port = "{port}"',
                     'interface = "socketcan"\nchannel = "can0"': can_lines}.items():
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = tmp_path / "hardware.toml"
    path.write_text(text)
    return path


def _checks(capsys: pytest.CaptureFixture[str]) -> dict[str, dict[str, str]]:
    return {c["name"]: c for c in json.loads(capsys.readouterr().out)["checks"]}


def _judged_lateness(check: dict[str, str], tick_hz: float = 100.0) -> None:
    """The timer check's status is the one its own numbers call for (the machine's load
    decides the numbers, not the verdict)."""
    p99_ms = float(re.search(r"p99 ([0-9.]+) ms", check["detail"])[1])  # type: ignore[index]
    assert check["status"] == lateness_status(p99_ms / 1e3, tick_hz), check


def test_the_timer_check_can_pass_warn_and_fail() -> None:
    assert [lateness_status(p99, 100.0) for p99 in (0.001, 0.002, 0.005, 0.01, 0.0101)] == [
        "PASS", "PASS", "WARN", "WARN", "FAIL"]


def test_a_missing_port_fails(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = hardware_config(tmp_path, tmp_path / "no-such-tty",
                             f'interface = "virtual"\nchannel = "doctor-{os.getpid()}"')
    assert main(["doctor", "--config", str(config), "--json"]) == 1
    checks = _checks(capsys)
    assert checks["rs485 port"]["status"] == "FAIL"
    assert "does not exist" in checks["rs485 port"]["detail"]
    assert checks["can interface"]["status"] == "PASS"
    _judged_lateness(checks["timer lateness"])


@pytest.mark.parametrize(("fault", "detail"), [
    ('{device="drive",kind="can_silence",start_s=0.0}', "no drive status within 1 s"),
    ('{device="drive",kind="drive_fault",start_s=0.0,code=5}', "the drive reports fault code 5"),
])
def test_a_silent_or_faulted_drive_fails_the_drive_check(
        capsys: pytest.CaptureFixture[str], fault: str, detail: str) -> None:
    """Every RS485 instrument answers (the simulated bench): the drive check is reached and
    fails on the drive alone."""
    code = main(["doctor", "--json", "--set", f"faults=[{fault}]"])
    checks = _checks(capsys)
    assert checks["sensor identity"]["status"] == "PASS", checks
    assert checks["drive status"]["status"] == "FAIL", checks["drive status"]
    assert checks["drive status"]["detail"].startswith(detail), checks["drive status"]
    assert code == 1


def test_a_bad_profile_is_exit_3(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["doctor", "--set", 'rs485.sensor.profile="nope"'])
    err = capsys.readouterr().err  # quoted by every assertion: a failure says what was printed
    assert code == 3, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert "rs485.sensor.profile" in lines[0] and "no profile 'nope'" in lines[0], err


def test_the_simulated_bench_answers_every_check(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["doctor", "--json", "--set", 'rs485.sensor.profile="count2000-sensor"'])
    checks = _checks(capsys)
    for name in ("rs485 port", "can interface", "sensor identity", "sensor latency",
                 "load_controller identity", "brake_monitor latency", "drive status"):
        assert checks[name]["status"] == "PASS", checks[name]
    assert "count2000-sensor" in checks["sensor identity"]["detail"]
    assert "state ENABLED" not in checks["drive status"]["detail"]
    assert checks["sensor sample counter"]["status"] == "WARN"  # count2000 has none
    assert "no sample_counter" in checks["sensor sample counter"]["detail"]
    # the tick budget and the timer depend on this machine's load: judged by their numbers
    budget = checks["tick budget"]
    p50, p99, share = (float(x) for x in re.findall(r"([0-9.]+) ms", budget["detail"])[:3])
    expected = "PASS" if p99 <= share else ("WARN" if p50 <= share else "FAIL")
    assert budget["status"] == expected, budget
    _judged_lateness(checks["timer lateness"])
    failed = any(c["status"] == "FAIL" for c in checks.values())
    assert code == (1 if failed else 0), checks


def test_extra_instruments_are_identified_and_read(capsys: pytest.CaptureFixture[str]) -> None:
    instruments = ('instruments=[{name="temps", profile="mb8art", unit=21, '
                   'emulate={channel_2_c={raw=30000}}}, '
                   '{name="supply", profile="eastron-sdm120", unit=22, values=["voltage_v"]}]')
    main(["doctor", "--json", "--set", instruments])
    checks = _checks(capsys)
    assert checks["instrument temps identity"]["status"] == "PASS"
    assert "identity 57" in checks["instrument temps identity"]["detail"]
    assert checks["instrument temps reading"]["status"] == "WARN"  # its open channel, named
    assert "channel_2_c: open circuit" in checks["instrument temps reading"]["detail"]
    assert checks["instrument supply reading"]["status"] == "PASS"
    assert checks["instrument supply reading"]["detail"].startswith("1 block(s)")


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[Path, str]]:
    with serve(tmp_path) as where:  # bench sim serve in another process, a group of its own
        yield where


# Two real processes (the served bench, then bench doctor), each a few seconds alone and 20-30 s
# at load 12 on this 2-core VM: deadlines that only a hung process reaches.
@pytest.mark.timeout(400)
def test_a_hardware_config_on_a_served_bench(tmp_path: Path, served: tuple[Path, str]) -> None:
    link, group = served
    config = hardware_config(tmp_path, link, f'interface = "udp_multicast"\nchannel = "{group}"')
    done = subprocess.run([sys.executable, "-m", "bench", "doctor", "--config", str(config)],
                          capture_output=True, text=True, timeout=180)
    lines = done.stdout.splitlines()
    for name in ("rs485 port", "can interface", "sensor identity", "load_controller identity",
                 "brake_monitor identity", "drive status"):
        assert any(line.startswith(f"PASS  {name}: ") for line in lines), done.stdout
    assert len(lines) == 11 and all(line[:4] in ("PASS", "WARN", "FAIL") for line in lines)
    failed = any(line.startswith("FAIL") for line in lines)
    assert done.returncode == (1 if failed else 0), (done.stdout, done.stderr)
