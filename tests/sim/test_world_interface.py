"""The World contract of docs/architecture.md: time, commands, blocks, sensor, snapshot."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bench.config import load_config
from sim.kernel import BRAKE_COLUMNS, MOTOR_COLUMNS
from sim.parameters import ControlParameters, MotorParameters
from sim.world import LoadMode, World, WorldParameters

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


@pytest.fixture(scope="module")
def paper_params() -> WorldParameters:
    return WorldParameters.from_config(load_config(CONFIGS / "motor" / "paper.toml").config)


@pytest.fixture(scope="module")
def bench_params() -> WorldParameters:
    return WorldParameters.from_config(load_config(CONFIGS / "bench" / "sim.toml").config)


def test_time_is_an_integer_step_count(paper_params: WorldParameters) -> None:
    world = World(paper_params, seed=0)
    assert world.control_hz == 10_000.0
    assert world.dt_s == pytest.approx(1e-4)
    block = world.advance(250)
    assert world.step_count == 250
    assert world.time_s == 250 / 10_000.0
    assert list(block.motor) == list(MOTOR_COLUMNS)
    assert list(block.brake) == list(BRAKE_COLUMNS)
    assert block.motor["t_s"][-1] == world.time_s
    assert np.allclose(np.diff(block.motor["t_s"]), 1e-4)
    assert len(block.brake["t_s"]) == 25  # 1 kHz rows
    assert block.brake["t_s"][-1] == world.time_s


def test_disabled_drive_applies_no_voltage_and_carries_no_current(
    paper_params: WorldParameters,
) -> None:
    world = World(paper_params, seed=0)
    world.set_drive(True, 100.0)
    world.advance(3000)
    assert world.snapshot().omega_rad_s > 50.0
    world.set_drive(False, 100.0)
    block = world.advance(100)
    for key in ("i_d_a", "i_q_a", "u_d_v", "u_q_v", "te_nm"):
        assert np.all(block.motor[key] == 0.0), key
    state = world.snapshot()
    assert not state.enabled
    assert state.omega_rad_s > 50.0  # free-wheeling: no torque, no load, nothing slows it


def test_chunked_and_single_advance_are_identical(bench_params: WorldParameters) -> None:
    def run(chunks: list[int]) -> tuple[np.ndarray, tuple[float, float]]:
        world = World(bench_params, seed=7)
        world.set_drive(True, 100.0)
        world.set_load(LoadMode.TORQUE, 30.0)
        parts = [world.advance(n).motor["omega_rad_s"] for n in chunks]
        reading = world.sensor()
        return np.concatenate(parts), (reading.torque_nm, reading.speed_rad_s)

    whole, last = run([6000])
    pieces, last_pieces = run([1, 999, 37, 2963, 2000])
    assert np.array_equal(whole, pieces)
    assert last == last_pieces


def test_seed_changes_only_the_sensor_noise(bench_params: WorldParameters) -> None:
    readings = []
    for seed in (1, 2):
        world = World(bench_params, seed=seed)
        world.set_drive(True, 100.0)
        world.advance(2000)
        readings.append(world.sensor().torque_nm)
    assert readings[0] != readings[1]


def test_steps_for_rounds_to_the_control_rate() -> None:
    motor = MotorParameters(
        inductance_d_h=0.026, inductance_q_h=0.026, resistance_ohm=2.4, inertia_kg_m2=0.0008,
        pole_pairs=4, flux_linkage_wb=0.143, rated_power_w=10000.0, rated_speed_rpm=955.0,
    )
    world = World(WorldParameters(motor=motor, control=ControlParameters(control_hz=7000.0)))
    assert world.steps_for(1.5) == 10500
    assert world.steps_for(1.0 / 7000.0 * 0.6) == 1


def test_bad_commands_are_refused(paper_params: WorldParameters) -> None:
    world = World(paper_params)
    with pytest.raises(ValueError, match="n_steps"):
        world.advance(-1)
    with pytest.raises(ValueError, match="ramp_rate"):
        world.set_load(LoadMode.TORQUE, 10.0, ramp_rate=0.0)
    with pytest.raises(ValueError):
        world.set_load(7, 10.0)  # type: ignore[arg-type]


def test_sensor_serves_its_own_samples(bench_params: WorldParameters) -> None:
    world = World(bench_params, seed=0)
    world.set_drive(True, 100.0)
    world.advance(10_000)
    reading = world.sensor()
    assert reading.sample_time_s == pytest.approx(1.0)
    assert reading.speed_rad_s == pytest.approx(100.0, rel=0.02)
    assert reading.power_w == pytest.approx(reading.torque_nm * reading.speed_rad_s)
    half_period = round(world.control_hz / bench_params.sensor.sample_hz / 2)
    assert half_period >= 1
    world.advance(half_period)  # half a sample period: no new sample yet
    assert world.sensor().sample_time_s == pytest.approx(1.0)


def test_sensor_buffer_holds_every_internal_sample_with_its_index(
        bench_params: WorldParameters) -> None:
    world = World(bench_params, seed=0)
    world.set_drive(True, 100.0)
    world.advance(10_000)  # 1 s
    rate = bench_params.sensor.sample_hz
    window = world.sensor_samples(40)
    assert window.newest_index == round(rate)  # one sample per 1 / rate, the first is 1
    assert window.newest_index == round(world.sensor().sample_time_s * rate)
    assert window.torque_nm[0] == world.sensor().torque_nm  # newest first
    assert window.speed_rad_s.size == 40
    assert window.speed_rad_s == pytest.approx(100.0, rel=0.05)
    world.advance(round(world.control_hz / rate))  # one more sample
    later = world.sensor_samples(40)
    assert later.newest_index == window.newest_index + 1
    assert later.torque_nm[1:] == pytest.approx(window.torque_nm[:-1])  # the same, moved on
