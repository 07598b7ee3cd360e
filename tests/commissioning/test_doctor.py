"""``bench doctor``: one line per check, exit 1 on a failure, 3 for a bad config; against the
simulated bench in process and a hardware config on ``bench sim serve`` in another process."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from bench.cli import main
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


def test_a_missing_port_and_a_silent_drive_fail(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    config = hardware_config(tmp_path, tmp_path / "no-such-tty",
                             f'interface = "virtual"\nchannel = "doctor-{os.getpid()}"')
    assert main(["doctor", "--config", str(config), "--json"]) == 1
    checks = _checks(capsys)
    assert checks["rs485 port"]["status"] == "FAIL"
    assert "does not exist" in checks["rs485 port"]["detail"]
    assert checks["can interface"]["status"] == "PASS"
    assert checks["timer lateness"]["status"] in ("PASS", "WARN")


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
    # the tick budget depends on this machine's load: judged, not assumed
    assert checks["tick budget"]["status"] in ("PASS", "WARN", "FAIL")
    assert code == (1 if checks["tick budget"]["status"] == "FAIL" else 0)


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
    assert done.returncode in (0, 1), done.stderr
