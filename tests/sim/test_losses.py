"""The world's losses (docs/losses.md): each term against its equation, and the balance of the
ground truth: p_dc_w = p_shaft_w + every loss + the change of stored energy, over a run."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bench.config import load_config
from bench.consistency import rated_point
from sim.world import LoadMode, World, WorldParameters

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
Columns = dict[str, np.ndarray]
LOSSES = ("p_copper_w", "p_iron_w", "p_friction_w", "p_inverter_w")


def _params(name: str) -> WorldParameters:
    return WorldParameters.from_config(load_config(CONFIGS / "motor" / name).config)


@pytest.fixture(scope="module")
def hub() -> WorldParameters:
    return _params("hub72v.toml")


def _run(params: WorldParameters, load_nm: float = 80.0) -> Columns:
    return _run_world(params, load_nm)[1]


def _run_world(params: WorldParameters, load_nm: float = 80.0) -> tuple[World, Columns]:
    """Enable at 60 rad/s, then (after 0.3 s) 100 rad/s with a load of ``load_nm``, then a load
    change and a speed change: 1.2 s of rows from the first 0.3 s on, all stored energies moving."""
    world = World(params, seed=0)
    world.set_drive(True, 60.0)
    world.advance(world.steps_for(0.3))
    parts = []
    world.set_drive(True, 100.0)
    world.set_load(LoadMode.IDEAL_TORQUE, load_nm, ramp_rate=400.0)
    parts.append(world.advance(world.steps_for(0.5)).motor)
    world.set_load(LoadMode.IDEAL_TORQUE, 0.5 * load_nm, ramp_rate=400.0)
    world.set_drive(True, 80.0)
    parts.append(world.advance(world.steps_for(0.7)).motor)
    return world, {name: np.concatenate([p[name] for p in parts]) for name in parts[0]}


def _stored_j(params: WorldParameters, run: Columns) -> np.ndarray:
    """Kinetic energy of the motor's rotor (the shaft power is taken at its end), magnetic
    energy 0.75 (L_d i_d^2 + L_q i_q^2) (amplitude-invariant dq) and the cogging potential."""
    m, rip = params.motor, params.ripple
    omega, i_d, i_q = run["omega_rad_s"], run["i_d_a"], run["i_q_a"]
    stored = (0.5 * m.inertia_kg_m2 * omega**2
              + 0.75 * (m.inductance_d_h * i_d**2 + m.inductance_q_h * i_q**2))
    if rip.cogging_amplitude_nm > 0:
        order = rip.cogging_order
        stored = stored + rip.cogging_amplitude_nm / order * np.cos(order * run["theta_rad"])
    return np.asarray(stored)


def _balance(params: WorldParameters, run: Columns) -> tuple[float, float]:
    """(energy in at the DC bus, what the shaft, the losses and the stores account for) in J,
    from the row after the first to the last (each row's powers are its step's means)."""
    dt = params.control.control_hz ** -1
    rows = slice(1, None)
    e_dc = float(run["p_dc_w"][rows].sum() * dt)
    e_out = float(sum(run[name][rows].sum() for name in ("p_shaft_w", *LOSSES)) * dt)
    stored = _stored_j(params, run)
    return e_dc, e_out + float(stored[-1] - stored[0])


@pytest.mark.parametrize("case", ["hub72v", "hub72v-two-mass", "paper-bench"])
def test_the_loss_terms_balance(hub: WorldParameters, case: str) -> None:
    if case == "hub72v":
        params = hub
    elif case == "hub72v-two-mass":
        params = hub.replace(mechanics=hub.mechanics.model_copy(update={
            "coupling": "two_mass", "load_inertia_kg_m2": 0.3, "coupling_stiffness_nm_rad": 2e4}))
    else:  # cogging, flux harmonics, a load inertia; R(T) on (the preset holds it at 0). No
        # iron loss: Table 1's L i_q is 40 x its lambda, an armature reaction no iron carries
        paper = _params("paper-bench.toml")
        params = paper.replace(motor=paper.motor.model_copy(update={
            "copper_temperature_coefficient_per_k": 0.00393, "viscous_friction_nm_s": 0.002}))
    run = _run(params, 80.0 if case != "paper-bench" else 30.0)
    e_dc, accounted = _balance(params, run)
    assert e_dc > 1e3
    for name in LOSSES if case != "paper-bench" else ("p_copper_w", "p_friction_w"):
        assert run[name][1:].sum() > 0, name  # every term takes part
    assert abs(accounted - e_dc) <= 1e-3 * e_dc  # the 0.1 %
    assert abs(accounted - e_dc) <= 1e-6 * e_dc  # in fact: RK4's error, far below it


def test_dc_power_is_terminal_power_plus_inverter_loss(hub: WorldParameters) -> None:
    world, run = _run_world(hub)
    np.testing.assert_allclose(run["p_dc_w"], run["p_terminal_w"] + run["p_inverter_w"])
    state = world.snapshot()
    assert state.dc_bus_current_a * state.dc_bus_v == pytest.approx(run["p_dc_w"][-1])
    assert state.dc_power_w == run["p_dc_w"][-1]


@pytest.mark.parametrize("ambient_c", [25.0, 70.0])
def test_copper_resistance_follows_the_winding_temperature(
    hub: WorldParameters, ambient_c: float
) -> None:
    """R(T) = R (1 + 0.00393 (T - 20)): 6.12 mOhm at 25 degC, 7.18 mOhm at 70 degC."""
    params = hub.replace(motor=hub.motor.model_copy(update={"ambient_temperature_c": ambient_c}))
    world, run = _run_world(params)
    steady = slice(-2000, None)  # the last 0.2 s: currents steady, so step means = end values
    i_sq = run["i_d_a"][steady] ** 2 + run["i_q_a"][steady] ** 2
    r = run["p_copper_w"][steady] / (1.5 * i_sq)
    temperature = world.snapshot().motor_temperature_c  # 450 s time constant: steady here
    assert ambient_c <= temperature < ambient_c + 1.0
    expected = 0.006 * (1 + 0.00393 * (temperature - 20.0))
    np.testing.assert_allclose(r, expected, rtol=2e-3)


def test_iron_loss_scales_with_frequency_and_flux(hub: WorldParameters) -> None:
    """No current (drive disabled, coasting): 100 W (f / f_r) + 80 W (f / f_r)^2 at magnet flux;
    under load the flux linkage |(lambda, L i_q)| raises both terms by its square (beta = 2)."""
    world = World(hub, seed=0)
    world.set_drive(True, 100.0)
    world.advance(world.steps_for(0.2))
    world.set_drive(False, 0.0)
    coast = world.advance(world.steps_for(0.05)).motor
    w = coast["omega_rad_s"][1:]
    ratio = w / hub.motor.rated_speed_rad_s
    expected = 100.0 * ratio + 80.0 * ratio**2
    np.testing.assert_allclose(coast["p_iron_w"][1:], expected, rtol=1e-3)
    assert coast["p_dc_w"][1:].max() == 0.0
    loaded = _run(hub)
    m = hub.motor
    last = {name: loaded[name][-1] for name in loaded}
    flux2 = ((m.flux_linkage_wb + m.inductance_d_h * last["i_d_a"]) ** 2
             + (m.inductance_q_h * last["i_q_a"]) ** 2) / m.flux_linkage_wb ** 2
    r = last["omega_rad_s"] / m.rated_speed_rad_s
    assert last["p_iron_w"] == pytest.approx((100.0 * r + 80.0 * r * r) * flux2, rel=2e-3)


def test_inverter_loss_from_current_voltage_and_switching_frequency(
    hub: WorldParameters,
) -> None:
    """Conduction 1.5 R_on |i|^2 (+ (6 / pi) V_0 |i|), switching (6 / pi) f E (V / V_r)
    (|i| / I_r): doubling the switching frequency adds exactly the switching part again."""
    inv = hub.inverter
    runs = {}
    for f_sw, v0 in ((16000.0, 0.0), (32000.0, 0.0), (16000.0, 0.8)):
        params = hub.replace(inverter=inv.model_copy(update={"switching_frequency_hz": f_sw,
                                                             "device_threshold_v": v0}))
        world = World(params, seed=0)
        world.set_drive(True, 100.0)
        world.set_load(LoadMode.IDEAL_TORQUE, 60.0)
        runs[f_sw, v0] = world.advance(world.steps_for(0.4)).motor
    base = runs[16000.0, 0.0]
    i_pk = np.hypot(base["i_d_a"][-1], base["i_q_a"][-1])
    sw = (6 / math.pi) * 16000.0 * 0.0005 * (72.0 / 48.0) * (i_pk / 100.0)
    assert base["p_inverter_w"][-1] == pytest.approx(1.5 * 0.001 * i_pk**2 + sw, rel=2e-3)
    assert runs[32000.0, 0.0]["p_inverter_w"][-1] == pytest.approx(
        base["p_inverter_w"][-1] + sw, rel=2e-3)
    knee = (6 / math.pi) * 0.8 * i_pk
    assert runs[16000.0, 0.8]["p_inverter_w"][-1] == pytest.approx(
        base["p_inverter_w"][-1] + knee, rel=2e-3)


def test_bus_voltage_sags_behind_the_source_resistance(hub: WorldParameters) -> None:
    params = hub.replace(inverter=hub.inverter.model_copy(update={"source_resistance_ohm": 0.02}))
    world = World(params, seed=0)
    world.set_drive(True, 100.0)
    world.set_load(LoadMode.IDEAL_TORQUE, 60.0)
    run = world.advance(world.steps_for(0.4)).motor
    state = world.snapshot()
    v, i = state.dc_bus_v, run["p_dc_w"][-1] / state.dc_bus_v
    assert v < 72.0 - 1.0
    assert v == pytest.approx(72.0 - 0.02 * i, rel=1e-3)  # the last step's current
    assert state.dc_bus_current_a == pytest.approx(i)


@pytest.mark.parametrize("preset, efficiency", [("hub72v.toml", 0.92), ("paper.toml", None)])
def test_rated_point_efficiency_matches_the_world(preset: str, efficiency: float | None) -> None:
    """``bench check``'s rated-point figures (bench.consistency.rated_point) are the world's
    steady state at rated speed and torque."""
    params = _params(preset)
    if efficiency is None:
        # Table 1: 48.9 kW of copper loss for 10 kW of output
        point = rated_point(params.motor, params.inverter)
        assert point.losses_w > params.motor.rated_power_w
        return
    assert rated_point(params.motor, params.inverter).efficiency == pytest.approx(
        efficiency, abs=0.01)
    world = World(params, seed=0)
    world.set_drive(True, params.motor.rated_speed_rad_s)
    world.advance(world.steps_for(1.2))  # J = 1.2 kg m^2: about 1 s to rated speed
    world.set_load(LoadMode.IDEAL_TORQUE, params.motor.rated_torque)
    run = world.advance(world.steps_for(0.6)).motor
    tail = slice(-1000, None)
    eta = run["p_shaft_w"][tail].mean() / run["p_dc_w"][tail].mean()
    point = rated_point(params.motor, params.inverter, world.snapshot().motor_temperature_c)
    assert eta == pytest.approx(point.efficiency, abs=0.001)
    assert run["p_copper_w"][tail].mean() == pytest.approx(point.copper_w, rel=0.01)
    assert run["p_iron_w"][tail].mean() == pytest.approx(point.iron_w, rel=0.01)
