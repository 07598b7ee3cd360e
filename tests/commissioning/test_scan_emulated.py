"""``bench.commissioning.scan`` on the emulated line: the units at their baud rate with their
identity and matching profile, nothing at another rate (the emulator reads the pty's termios)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from bench.commissioning import scan
from bench.config import DEFAULT_BENCH_CONFIG, load_config
from bench.devices import shipped_profiles
from drivers import ModbusRtuClient, NoReply, TorqueSensor
from sim.emulators import Rs485LineEmulator, line_instruments
from sim.world import World, WorldParameters
from wire.profiles import load_profile

pytestmark = pytest.mark.timeout(60)
DEVICES = Path(__file__).resolve().parents[2] / "configs" / "devices"


@pytest.fixture(scope="module")
def line() -> Iterator[Rs485LineEmulator]:
    world = World(WorldParameters.from_config(load_config(DEFAULT_BENCH_CONFIG).config), seed=0)
    sensor = load_profile(DEVICES / "count2000-sensor.toml")
    instruments = line_instruments(world.params, sensor_unit=7, sensor_profile=sensor)
    emulator = Rs485LineEmulator(world, instruments, bauds={7: 19200, 2: 115200, 3: 115200})
    with emulator:
        yield emulator


def test_scan_finds_each_unit_at_its_baud_rate_with_its_profile(line: Rs485LineEmulator) -> None:
    result = scan(line.path, list(range(1, 11)), [19200, 115200], ["N"], 0.02, shipped_profiles())
    found = [(f["unit"], f["baud"], f["profile"]) for f in result.found]
    assert found == [(7, 19200, None), (2, 115200, "load-controller-emulated"),
                     (3, 115200, "brake-monitor-emulated")]
    assert result.tried == 20
    assert result.found[1]["identity"] == {"function": 3, "address": 0xF0,
                                           "words": [0x0202, 0x0100], "value": 0x0202}


def test_a_master_at_another_baud_rate_gets_no_reply(line: Rs485LineEmulator) -> None:
    sensor = load_profile(DEVICES / "count2000-sensor.toml")
    with ModbusRtuClient(line.path, baudrate=9600, timeout_s=0.02, retries=0) as client, \
            pytest.raises(NoReply):
        TorqueSensor(client, unit=7, profile=sensor).read()
    before = line.counts["wrong_baud"]
    with ModbusRtuClient(line.path, baudrate=19200, timeout_s=0.05, retries=0) as client:
        assert TorqueSensor(client, unit=7, profile=sensor).read().torque_nm == pytest.approx(
            0.0, abs=0.2)
    assert line.counts["wrong_baud"] == before


def test_a_unit_with_its_own_baud_rate_is_switched_to_it(line: Rs485LineEmulator) -> None:
    """One client, units at two rates: the port follows each unit's own settings."""
    sensor = load_profile(DEVICES / "count2000-sensor.toml")
    with ModbusRtuClient(line.path, baudrate=115200, timeout_s=0.05, retries=0) as client:
        client.set_unit_serial(7, 19200, "N")
        reading = TorqueSensor(client, unit=7, profile=sensor)
        identity = client.read_holding_registers(2, 0xF0, 2)
        assert reading.read().speed_rpm >= 0 and identity == (0x0202, 0x0100)
        assert reading.read().speed_rpm >= 0
