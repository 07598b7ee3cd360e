"""``bench probe`` and ``bench scan`` against a Modbus slave the project did not write: pymodbus's
serial server in another process on a pty, serving the test profile's registers (float32 low
word first, a scaled raw count with an offset, an int32 low word first, a counter on 04)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.commissioning.slaves import bench, pymodbus_slave

pytestmark = pytest.mark.timeout(90)
HERE = Path(__file__).resolve().parent
PROFILE = HERE / "pymodbus-test-sensor.toml"


@pytest.fixture(scope="module")
def slave(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    link = tmp_path_factory.mktemp("pymodbus") / "rs485"
    with pymodbus_slave(HERE / "pymodbus_slave.py", link):
        yield link


def test_probe_reads_the_values_pymodbus_serves(slave: Path) -> None:
    done = bench("probe", "--port", str(slave), "--unit", "5", "--profile", str(PROFILE),
                 "--count", "5", "--json")
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["values"] == {"torque_nm": 42.5, "speed_rpm": 955.0, "power_w": 4250.0,
                                "sample_counter": 7.0}
    assert report["errors"] == {}
    assert 0 < report["latency_p50_s"] <= report["latency_max_s"] < 1.0


def test_probe_prints_engineering_values_with_units(slave: Path) -> None:
    done = bench("probe", "--port", str(slave), "--unit", "5", "--profile", str(PROFILE),
                 "--count", "2")
    assert done.returncode == 0, done.stderr
    lines = [line.split() for line in done.stdout.splitlines()]
    assert ["torque_nm", "42.5", "Nm"] in lines and ["speed_rpm", "955", "rpm"] in lines
    assert any(line[:2] == ["latency", "p50"] for line in lines)


def test_a_nan_float_and_a_count_out_of_range_are_one_error_line_and_exit_1(slave: Path) -> None:
    done = bench("probe", "--port", str(slave), "--unit", "9", "--profile", str(PROFILE),
                 "--count", "2", "--json")
    assert done.returncode == 1
    errors = json.loads(done.stdout)["errors"]
    assert set(errors) == {"torque_nm", "speed_rpm"}
    assert errors["torque_nm"].endswith("torque_nm: nan is not a number")
    assert errors["speed_rpm"].endswith("speed_rpm: raw 9000 outside [0, 8000]")
    (line,) = done.stderr.splitlines()
    assert line.startswith("bench: error: pymodbus-test-sensor (unit 9) on ") and "nan" in line


def test_scan_finds_the_pymodbus_units_among_1_to_247(slave: Path) -> None:
    # pymodbus answers in 5-20 ms on this shared machine: a wait it always meets (the 0.02 s
    # scan of 247 units is the benchmark's, on the project's emulator)
    done = bench("scan", "--port", str(slave), "--units", "1-247", "--baud", "115200",
                 "--parity", "N", "--timeout", "0.08", "--json")
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["tried"] == 247
    assert [(f["unit"], f["baud"], f["parity"]) for f in report["found"]] == [
        (5, 115200, "N"), (9, 115200, "N"), (11, 115200, "N")]
    assert all(f["identity"] is None and f["profile"] is None for f in report["found"])


def test_a_bad_profile_is_exit_3_naming_file_and_key(tmp_path: Path, slave: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(PROFILE.read_text().replace('type = "float32"', 'type = "float16"'))
    done = bench("probe", "--port", str(slave), "--unit", "5", "--profile", str(bad))
    assert done.returncode == 3
    (line,) = done.stderr.splitlines()
    assert f"{bad}: values.torque_nm.type: must be one of" in line


def test_a_value_the_device_does_not_have_is_one_error_line_and_exit_1(
        tmp_path: Path, slave: Path) -> None:
    moved = tmp_path / "moved.toml"
    moved.write_text(PROFILE.read_text().replace("address = 100", "address = 102"))
    done = bench("probe", "--port", str(slave), "--unit", "5", "--profile", str(moved))
    assert done.returncode == 1
    (line,) = done.stderr.splitlines()
    assert "sample_counter" in line and "illegal data address" in line


def test_the_brake_monitor_driver_reads_another_layout_through_its_profile(slave: Path) -> None:
    from drivers import BrakeMonitor, ModbusRtuClient
    from wire.profiles import load_profile
    from wire.registers import BrakeStatus

    profile = load_profile(HERE / "pymodbus-test-brake.toml")
    with ModbusRtuClient(str(slave), timeout_s=0.2) as client:
        monitor = BrakeMonitor(client, 11, profile=profile)
        reading = monitor.read()
        assert len(monitor.read_plan()) == 1  # adjacent input registers: one read
    assert (reading.coil_current_a, reading.coil_temperature_c) == (1.25, 61.5)
    assert reading.water_inlet_c == pytest.approx(20.5)
    assert reading.water_outlet_c == pytest.approx(-1.0)
    assert reading.water_flow_l_min == pytest.approx(3.12)
    assert reading.status == BrakeStatus.LOW_FLOW


def test_the_sample_buffer_reader_reads_what_pymodbus_serves(slave: Path) -> None:
    """drivers.sensor_samples against a buffer pymodbus serves (words made with struct in the
    slave): the newest k samples in order, each with its index, none twice, none missed."""
    from drivers import ModbusRtuClient
    from drivers.sensor_samples import SampleBufferReader
    from wire.profiles import parse_profile

    profile = parse_profile({
        "device": {"name": "buffered", "role": "torque_sensor"},
        "values": {"torque_nm": {"address": 16, "type": "float32"},
                   "speed_rpm": {"address": 18, "type": "int16"}},
        "samples": {"address": 0x0100, "depth": 60, "values": {
            "torque_nm": {"type": "int16", "scale": 0.02},
            "speed_rad_s": {"type": "int16", "scale": 0.01}}},
    }, "test")
    with ModbusRtuClient(str(slave), timeout_s=0.2) as client:
        reader = SampleBufferReader(client, 5, profile, per_read=40)
        first = reader.read()
        again = reader.read()
    assert first.newest_index == 1000
    assert first.index.tolist() == list(range(961, 1001))  # oldest first
    assert first.torque_nm == pytest.approx((4000 + first.index) * 0.02)
    assert first.speed_rad_s == pytest.approx(-first.index * 0.01)
    assert first.missed == 0
    assert again.index.size == 0 and again.missed == 0 and reader.missed == 0  # nothing new

