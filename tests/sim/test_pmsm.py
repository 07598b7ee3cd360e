"""The motor model against its equations: steady state, eq. (9)-(11) residuals, energy balance,
torque ripple from each modelled cause, and protocol events on step boundaries."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bench.config import load_config
from sim.losses import steady_point
from sim.parameters import InverterParameters, RippleParameters
from sim.ripple import predicted_ripple
from sim.step_load import simulate_step_load
from sim.world import LoadMode, World, WorldParameters

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
Columns = dict[str, np.ndarray]


@pytest.fixture(scope="module")
def paper() -> WorldParameters:
    return WorldParameters.from_config(load_config(CONFIGS / "motor" / "paper.toml").config)


@pytest.fixture(scope="module")
def paper_run(paper: WorldParameters) -> Columns:
    return simulate_step_load(paper)


def _window(run: Columns, start: float, stop: float = math.inf) -> Columns:
    t = run["t_s"]
    keep = (t >= start) & (t <= stop)
    return {name: values[keep] for name, values in run.items()}


def test_steady_state_current_and_speed(paper: WorldParameters, paper_run: Columns) -> None:
    loaded = _window(paper_run, 4.0)
    no_load = _window(paper_run, 1.0, 1.5)
    expected_iq = 100.0 / (1.5 * paper.motor.pole_pairs * paper.motor.flux_linkage_wb)
    assert loaded["i_q_a"].mean() == pytest.approx(expected_iq, rel=1e-3)
    assert abs(loaded["i_d_a"]).max() < 1e-3 * expected_iq
    assert loaded["omega_rad_s"].mean() == pytest.approx(100.0, rel=1e-3)
    assert no_load["omega_rad_s"].mean() == pytest.approx(100.0, rel=1e-3)
    assert loaded["te_nm"].mean() == pytest.approx(100.0, rel=1e-3)


def test_speed_rises_along_the_configured_ramp(paper_run: Columns) -> None:
    """The paper's ~0.5 s rise comes from the 200 rad/s^2 reference ramp of paper.toml."""
    t, omega = paper_run["t_s"], paper_run["omega_rad_s"]
    first_at_99 = t[np.flatnonzero(omega >= 99.0)[0]]
    assert 0.49 <= first_at_99 <= 0.52
    assert np.interp(0.25, t, omega) == pytest.approx(50.0, abs=1.0)


def _rhs(motor: Any, i_d: np.ndarray, i_q: np.ndarray, omega: np.ndarray, u_d: np.ndarray,
         u_q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (9) (standard signs) and eq. (10) of the ideal dq model, and for each current the sum
    of the magnitudes of its right-hand-side terms (the scale a residual is judged against)."""
    ld, lq, r, p, lam = (motor.inductance_d_h, motor.inductance_q_h, motor.resistance_ohm,
                         motor.pole_pairs, motor.flux_linkage_wb)
    w_e = p * omega
    terms_d = (u_d / ld, -r / ld * i_d, lq / ld * w_e * i_q)
    terms_q = (u_q / lq, -r / lq * i_q, -ld / lq * w_e * i_d, -lam * w_e / lq)
    te = 1.5 * p * (lam * i_q + (ld - lq) * i_d * i_q)
    return (sum(terms_d), sum(terms_q), te, sum(np.abs(x) for x in terms_d),
            sum(np.abs(x) for x in terms_q))


def _relative_residuals(motor: Any, run: Columns) -> dict[str, np.ndarray]:
    """Finite differences of the recorded states minus the right-hand sides (trapezoidal, with
    the voltage and load held over each step as the drive and the protocol hold them), relative
    to the size of the right-hand side's terms."""
    dt = run["t_s"][1] - run["t_s"][0]
    i_d, i_q, omega = run["i_d_a"], run["i_q_a"], run["omega_rad_s"]
    u_d, u_q, tm = run["u_d_v"][1:], run["u_q_v"][1:], run["tm_nm"][1:]
    a = _rhs(motor, i_d[:-1], i_q[:-1], omega[:-1], u_d, u_q)
    b = _rhs(motor, i_d[1:], i_q[1:], omega[1:], u_d, u_q)
    te = 0.5 * (a[2] + b[2])
    friction = motor.viscous_friction_nm_s * omega[1:]
    domega = (te - tm - friction) / motor.inertia_kg_m2
    omega_scale = (np.abs(te) + np.abs(tm) + np.abs(friction)) / motor.inertia_kg_m2
    out = {}
    for name, x, rhs, scale in (
        ("i_d", i_d, 0.5 * (a[0] + b[0]), 0.5 * (a[3] + b[3])),
        ("i_q", i_q, 0.5 * (a[1] + b[1]), 0.5 * (a[4] + b[4])),
        ("omega", omega, domega, omega_scale),
    ):
        floor = 1e-3 * scale.max()  # no-load: all terms near zero
        out[name] = (np.diff(x) / dt - rhs) / np.maximum(scale, floor)
    return out


def test_trajectory_satisfies_eq_9_to_11(paper: WorldParameters, paper_run: Columns) -> None:
    run = paper_run
    te = _rhs(paper.motor, run["i_d_a"], run["i_q_a"], run["omega_rad_s"], run["u_d_v"],
              run["u_q_v"])[2]
    assert np.allclose(te, run["te_nm"], rtol=0, atol=1e-9)  # eq. (10)
    t = run["t_s"][1:]
    steady = ((t > 0.6) & (t < 1.5)) | (t > 1.6)
    residuals = _relative_residuals(paper.motor, run)
    dt = run["t_s"][1] - run["t_s"][0]
    omega = run["omega_rad_s"]
    residuals["theta"] = (np.diff(run["theta_rad"]) / dt - 0.5 * (omega[:-1] + omega[1:])) / (
        np.abs(omega).max()
    )  # eq. (12)
    for name, residual in residuals.items():
        assert np.abs(residual[steady]).max() < 1e-6, name
        # Start, end of the ramp and the load step: the states bend within one step (the speed
        # moves 12 % per step after the step), and the trapezoid's own truncation error shows.
        assert np.abs(residual).max() < 0.1, name


def test_residual_check_detects_a_wrong_parameter(
    paper: WorldParameters, paper_run: Columns
) -> None:
    """The same check against a flux linkage 1 % off fails: the bound above means something."""
    wrong = paper.motor.model_copy(update={"flux_linkage_wb": paper.motor.flux_linkage_wb * 1.01})
    t = paper_run["t_s"][1:]
    residual = _relative_residuals(wrong, paper_run)
    assert np.abs(residual["i_q"][t > 2.0]).max() > 1e-4  # 100 x the bound


def _energy_terms(params: WorldParameters, run: Columns) -> dict[str, float]:
    m, rip = params.motor, params.ripple
    dt = run["t_s"][1] - run["t_s"][0]
    i_d, i_q, omega = run["i_d_a"], run["i_q_a"], run["omega_rad_s"]

    def trapz(x: np.ndarray) -> np.ndarray:
        return 0.5 * (x[:-1] + x[1:])

    p_in = 1.5 * (run["u_d_v"][1:] * trapz(i_d) + run["u_q_v"][1:] * trapz(i_q))
    p_cu = 1.5 * m.resistance_ohm * trapz(i_d**2 + i_q**2)
    p_out = run["tm_nm"][1:] * trapz(omega) + m.viscous_friction_nm_s * trapz(omega**2)
    order, amp = rip.cogging_order, rip.cogging_amplitude_nm
    cogging_potential = (amp / order * np.cos(order * run["theta_rad"])) if amp > 0 else 0 * omega
    stored = (0.5 * m.inertia_kg_m2 * omega**2
              + 0.75 * (m.inductance_d_h * i_d**2 + m.inductance_q_h * i_q**2)
              + cogging_potential)
    return {
        "input": float(p_in.sum() * dt),
        "copper": float(p_cu.sum() * dt),
        "output": float(p_out.sum() * dt),
        "stored": float(stored[-1] - stored[0]),
    }


@pytest.mark.parametrize(
    "ripple",
    [RippleParameters(), RippleParameters(flux_h5_pu=0.02, flux_h7_pu=0.01, cogging_order=48,
                                          cogging_amplitude_nm=2.0)],
    ids=["ideal", "flux-harmonics-and-cogging"],
)
def test_energy_balance(paper: WorldParameters, ripple: RippleParameters) -> None:
    params = paper.replace(ripple=ripple)
    run = simulate_step_load(params)
    e = _energy_terms(params, run)
    balance = e["copper"] + e["output"] + e["stored"]
    assert e["input"] > 1e5
    assert balance == pytest.approx(e["input"], rel=0.01)
    assert abs(balance - e["input"]) < 1e-3 * e["input"]  # in fact far better than 1 %


def test_ideal_model_has_no_steady_torque_ripple(paper_run: Columns) -> None:
    loaded = _window(paper_run, 2.5)
    no_load = _window(paper_run, 1.0, 1.5)
    assert np.ptp(loaded["te_nm"]) < 1e-6 * loaded["te_nm"].mean()
    assert np.ptp(no_load["te_nm"]) < 1e-6


def _order_amplitude(theta: np.ndarray, values: np.ndarray, order: float) -> float:
    """Amplitude of the ``order``-th harmonic per revolution (a DFT at that order over whole
    revolutions of the recorded angle)."""
    revolutions = int((theta[-1] - theta[0]) // (2 * math.pi))
    keep = theta - theta[0] < revolutions * 2 * math.pi
    return float(2 * np.abs(np.mean(values[keep] * np.exp(-1j * order * theta[keep]))))


RIPPLE_CASES = {
    "cogging": RippleParameters(cogging_order=48, cogging_amplitude_nm=1.0),
    "flux_h5": RippleParameters(flux_h5_pu=0.01),
    "flux_h7": RippleParameters(flux_h7_pu=0.01),
    "current_offset": RippleParameters(current_offset_a=1.0),
    "current_gain": RippleParameters(current_gain_error=0.05),
}


@pytest.mark.parametrize("case", list(RIPPLE_CASES))
def test_each_ripple_source_gives_its_order_and_amplitude(
    paper: WorldParameters, case: str
) -> None:
    """A heavy, slow-controlled shaft (2 Hz speed loop, 0.05 kg m^2) so the loop cannot react at
    the ripple frequencies; 50 Nm load at 100 rad/s, 1 s of steady state."""
    ripple = RIPPLE_CASES[case]
    params = paper.replace(
        ripple=ripple,
        mechanics=paper.mechanics.model_copy(update={"load_inertia_kg_m2": 0.05}),
        control=paper.control.model_copy(update={"speed_bandwidth_hz": 2.0}),
    )
    world = World(params)
    world.set_drive(True, 100.0)
    world.set_load(LoadMode.IDEAL_TORQUE, 50.0, ramp_rate=100.0)
    world.advance(world.steps_for(2.0))
    block = world.advance(world.steps_for(1.0)).motor
    te, theta = block["te_nm"], block["theta_rad"]
    (component,) = predicted_ripple(params.motor, ripple, float(te.mean()))
    amplitude = _order_amplitude(theta, te, component.order)
    assert amplitude == pytest.approx(component.amplitude_nm, rel=0.05)
    for other in (1, 2, 3, 4, 8, 24, 48):  # nothing at the orders of the other causes
        if other != component.order:
            assert _order_amplitude(theta, te, other) < 0.05 * component.amplitude_nm, other


@pytest.mark.parametrize("control_hz", [10_000.0, 7_000.0])
def test_load_step_lands_on_a_step_boundary(paper: WorldParameters, control_hz: float) -> None:
    control = paper.control.model_copy(
        update={"control_hz": control_hz, "current_bandwidth_hz": control_hz / 10}
    )
    run = simulate_step_load(paper.replace(control=control), duration_s=1.6)
    t, tm = run["t_s"], run["tm_nm"]
    step = round(1.5 * control_hz)
    assert len(t) == round(1.6 * control_hz)
    assert t[step - 1] == 1.5  # row k is t = k / control_hz, exactly
    assert np.all(tm[:step] == 0.0)  # no load up to and including t = 1.5 s
    assert np.all(tm[step:] == 100.0)  # the load from the first step after 1.5 s


def test_voltage_limited_inverter_caps_the_speed(paper: WorldParameters) -> None:
    """Table 1 on a 72 V bus: the back-EMF limits the no-load speed to u_max / (p lambda)."""
    params = paper.replace(inverter=InverterParameters(kind="limited", dc_bus_v=72.0))
    run = simulate_step_load(params, load_torque_nm=0.0, step_time_s=1.0, duration_s=1.0)
    u = np.hypot(run["u_d_v"], run["u_q_v"])
    u_max = 72.0 / math.sqrt(3.0)
    assert u.max() <= u_max * (1 + 1e-12)
    top = u_max / (params.motor.pole_pairs * params.motor.flux_linkage_wb)
    assert run["omega_rad_s"][-1000:].mean() == pytest.approx(top, rel=0.02)
    assert run["omega_rad_s"][-1000:].mean() < 80.0


def test_mtpa_when_the_inductances_differ(paper: WorldParameters) -> None:
    motor = paper.motor.model_copy(update={"inductance_d_h": 0.02, "inductance_q_h": 0.04})
    run = simulate_step_load(paper.replace(motor=motor), duration_s=2.5)
    loaded = _window(run, 2.2)
    i_d, i_q = loaded["i_d_a"].mean(), loaded["i_q_a"].mean()
    dl, lam = motor.inductance_q_h - motor.inductance_d_h, motor.flux_linkage_wb
    assert i_d < -1.0
    assert i_d == pytest.approx((lam - math.sqrt(lam**2 + 8 * dl**2 * i_q**2)) / (4 * dl), rel=1e-3)
    assert loaded["te_nm"].mean() == pytest.approx(100.0, rel=1e-3)


def test_consistent_hub_motor_runs_its_rated_point_inside_the_72_v_limit() -> None:
    """hub72v.toml's derivation: 100 Nm at 100 rad/s needs i_q = 222 A and |u| = 35.0 V of the
    air gap; its friction (3 Nm) and iron loss (2.3 Nm) take i_q to 228 A and |u| to 35.3 V."""
    params = WorldParameters.from_config(load_config(CONFIGS / "motor" / "hub72v.toml").config)
    run = simulate_step_load(params)
    loaded = _window(run, 4.0)
    u = np.hypot(loaded["u_d_v"], loaded["u_q_v"])
    assert loaded["omega_rad_s"].mean() == pytest.approx(100.0, rel=1e-3)
    point = steady_point(params.motor, params.inverter, 100.0, 100.0, 25.0)  # winding warmed < 1 K
    assert point.i_q_a == pytest.approx(228.0, rel=2e-3)
    assert loaded["i_q_a"].mean() == pytest.approx(point.i_q_a, rel=2e-3)
    assert u.mean() == pytest.approx(35.3, rel=0.01)
    assert np.hypot(run["u_d_v"], run["u_q_v"]).max() <= 72.0 / math.sqrt(3.0) * (1 + 1e-12)
