"""TorqueSensor against the emulated sensor on a pty, serving a real World."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from drivers import ModbusRtuClient, TorqueSensor, WrongDevice
from sim.emulators import Rs485LineEmulator, SensorEmulator
from sim.world import LoadMode, World
from wire.profiles import load_profile
from wire.registers import SensorStatus

DEVICES = Path(__file__).resolve().parents[2] / "configs" / "devices"

pytestmark = pytest.mark.timeout(30)


def run(world: World, seconds: float) -> None:
    world.advance(world.steps_for(seconds))


def _spin_up(world: World) -> None:
    world.set_drive(True, 100.0)
    world.set_load(LoadMode.CURRENT, 0.5)
    run(world, 0.5)


def test_read_gives_the_sensor_sample_of_the_world(world: World, client: ModbusRtuClient) -> None:
    _spin_up(world)
    sensor = TorqueSensor(client)
    sample = sensor.read()
    truth = world.sensor()
    assert truth.torque_nm > 10  # the brake is loading the motor
    assert sample.torque_nm == pytest.approx(truth.torque_nm, abs=0.005)
    assert sample.speed_rad_s == pytest.approx(truth.speed_rad_s, abs=0.1 * 2 * math.pi / 60)
    assert sample.power_w == pytest.approx(truth.torque_nm * truth.speed_rad_s, abs=0.06)
    assert sample.sample_count == round(truth.sample_time_s * world.params.sensor.sample_hz)
    assert sample.status == SensorStatus(0)
    run(world, 0.01)
    later = sample.sample_count + round(0.01 * world.params.sensor.sample_hz)  # 10 ms later
    assert sensor.read().sample_count == later


def test_tare_zeroes_and_clear_restores(world: World, client: ModbusRtuClient) -> None:
    _spin_up(world)
    sensor = TorqueSensor(client)
    before = sensor.read().torque_nm
    sensor.tare()
    tared = sensor.read()
    assert tared.torque_nm == pytest.approx(0.0, abs=0.005)
    assert SensorStatus.TARED in tared.status
    sensor.clear_tare()
    cleared = sensor.read()
    assert cleared.torque_nm == pytest.approx(before, abs=0.005)
    assert SensorStatus.TARED not in cleared.status


SENSOR_PROFILES = ["dyn200-emulated", "count2000-sensor", "float32-lowfirst-sensor"]


@pytest.mark.parametrize("name", SENSOR_PROFILES)
def test_any_sensor_profile_served_is_read_back_through_it(world: World, name: str) -> None:
    _spin_up(world)
    profile = load_profile(DEVICES / f"{name}.toml")
    emulated = SensorEmulator(1000.0, 500.0, profile=profile)
    with Rs485LineEmulator(world, {1: emulated}) as line, ModbusRtuClient(line.path) as client:
        sensor = TorqueSensor(client, profile=profile)
        sample = sensor.read()
        assert len(sensor.read_plan()) == 1  # adjacent values: one block read
        if profile.identity is not None:
            assert sensor.identify()[0] == profile.identity.device_type
    truth = world.sensor()
    half_count = {"dyn200-emulated": 0.00501, "count2000-sensor": 0.0501}
    resolution = half_count.get(name, 1e-4)
    assert sample.torque_nm == pytest.approx(truth.torque_nm, abs=resolution)
    assert sample.speed_rpm == pytest.approx(truth.speed_rad_s * 60 / (2 * math.pi), abs=0.5)


def test_the_other_word_order_reads_garbage(world: World) -> None:
    _spin_up(world)
    profile = load_profile(DEVICES / "float32-lowfirst-sensor.toml")
    swapped = profile.model_copy(update={"device": profile.device.model_copy(
        update={"word_order": "high_first"})})
    with Rs485LineEmulator(world, {1: SensorEmulator(1000.0, 500.0, profile=profile)}) as line, \
            ModbusRtuClient(line.path) as client:
        wrong = TorqueSensor(client, profile=swapped).read()
    assert wrong.torque_nm != pytest.approx(world.sensor().torque_nm, abs=1.0)


def test_overrange_bit(world: World) -> None:
    _spin_up(world)
    with Rs485LineEmulator(world, {1: SensorEmulator(1000.0, range_nm=5.0)}) as line, \
            ModbusRtuClient(line.path) as client:
        assert SensorStatus.OVERRANGE in TorqueSensor(client).read().status


def test_identify_checks_the_device_type(client: ModbusRtuClient) -> None:
    assert TorqueSensor(client).identify() == (0x0201, 0x0100)
    with pytest.raises(WrongDevice, match=r"unit 2.*expected 0x0201"):
        TorqueSensor(client, unit=2).identify()


def test_read_plan_is_one_nine_register_read(client: ModbusRtuClient) -> None:
    (size,) = TorqueSensor(client).read_plan()
    assert size == TorqueSensor.READ_SIZE
    assert (size.request_bytes, size.reply_bytes) == (8, 23)
