"""The fitted model run on the recorded protocols, given their own recorded commands: the
ripple causes that reproduce the measured orders through the drive's own loops, and the
validation (NRMSE of speed and torque, the orders side by side).

The measured orders are the air-gap torque's in closed loop: the drive's speed loop reacts to
the ripple (by +6-8 % at 382 Hz and 764 Hz on the paper's bench), so the cause amplitudes are
found by running the fitted model and scaling each cause until its order matches (a fixed
point, linear in each cause), starting from the open-loop relations of ``sim.ripple``.
Only ``|7 h7 - 5 h5|`` is identifiable from the 6th electrical order: it is written as
``flux_h5_pu`` with ``flux_h7_pu = 0``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from bench.config.schema import Config
from bench.config.sections import ProtocolSection
from bench.fit.estimate import Estimate, FloatArray
from bench.fit.identify import SENSOR, FitResult, _column, _config
from bench.fit.orders import fit_orders
from bench.protocols import build_protocol
from bench.recording import Recording
from bench.recording.topics import CONTROL
from sim.world import World, WorldParameters
from wire.registers import LoadMode

ITERATIONS = 2  # the causes are linear in their orders: two passes reach 0.1 %
CAUSE_KEYS = {"cogging": "cogging_amplitude_nm", "flux_harmonics": "flux_h5_pu",
              "current_offset": "current_offset_a", "current_gain": "current_gain_error"}


def cause_orders(p: int, cogging_order: int) -> dict[str, int]:
    """The mechanical order each modelled cause of ripple shows at (``sim.ripple``)."""
    orders = {"flux_harmonics": 6 * p, "current_offset": p, "current_gain": 2 * p}
    if cogging_order > 0:
        orders["cogging"] = cogging_order
    return orders


def _measured(result: FitResult) -> dict[int, dict[str, Any]]:
    return {row["mechanical_order"]: row for row in result.ripple_orders}


def _open_loop(result: FitResult, tables: dict[str, Any], orders: dict[str, int]) -> None:
    """First guess of each cause from its measured order (``sim.ripple``'s relations inverted);
    a cause whose order is not present is 0."""
    measured = _measured(result)
    motor, ripple = tables["motor"], tables.setdefault("ripple", {})
    kt = 1.5 * int(motor["pole_pairs"]) * float(motor["flux_linkage_wb"])
    torque = abs(result.value("ripple_mean_torque_nm")) or 1.0
    guess = {"cogging": 1.0, "flux_harmonics": 1.0 / (5.0 * torque),
             "current_offset": math.sqrt(3.0) / (2.0 * kt), "current_gain": math.sqrt(3.0) / torque}
    for cause, order in orders.items():
        row = measured.get(order)
        ripple[CAUSE_KEYS[cause]] = float(row["amplitude_nm"] * guess[cause]) if row else 0.0
    ripple["flux_h7_pu"] = 0.0


def world_of(tables: dict[str, Any]) -> WorldParameters:
    """The simulated world of a fitted preset's tables."""
    return WorldParameters.from_config(Config.model_validate(tables))


def run_protocol(tables: dict[str, Any], recording: Recording) -> dict[str, FloatArray]:
    """The fitted model given the recorded run's own commands, tick by tick: the drive enabled
    as the protocol's schedule says, at the recorded speed reference; the brake at the host's
    recorded current command (the load controller in current mode, as the runner sets it).
    The /sim/motor columns at control rate over the protocol."""
    stored = _config(recording)
    tick_hz = float(stored.get("bench", {}).get("tick_hz", 100.0))
    settings = ProtocolSection.model_validate(stored.get("protocol", {}))
    schedule = build_protocol(recording.run.protocol if recording.run else settings.name,
                              settings, tick_hz).schedule
    t_cmd = _column(recording, CONTROL, "t_s")
    speed_cmd = _column(recording, CONTROL, "speed_reference_rad_s")
    current_cmd = _column(recording, CONTROL, "current_command_a")
    world = World(world_of(tables), seed=0)
    per_tick = world.steps_for(1.0 / tick_hz)
    world.set_load(LoadMode.CURRENT, 0.0)
    blocks = []
    for tick in range(schedule.duration_ticks):
        row = min(int(np.searchsorted(t_cmd, tick / tick_hz + 1e-9, side="right")) - 1,
                  t_cmd.size - 1)
        if row >= 0:
            world.set_drive(schedule.drive_enabled(tick), float(speed_cmd[row]))
            world.set_load(LoadMode.CURRENT, float(current_cmd[row]))
        blocks.append(world.advance(per_tick).motor)
    return {name: np.concatenate([b[name] for b in blocks]) for name in blocks[0]}


def _model_orders(run: dict[str, FloatArray], window: tuple[float, float],
                  orders: list[int]) -> dict[int, dict[str, float]]:
    keep = (run["t_s"] >= window[0]) & (run["t_s"] < window[1])
    w = float(np.mean(run["omega_rad_s"][keep]))
    return fit_orders(run["t_s"][keep], run["te_nm"][keep], w, orders)[0]


def fit_ripple_causes(result: FitResult, tables: dict[str, Any],
                      recording: Recording) -> dict[str, FloatArray]:
    """Write the ripple causes into ``tables`` (in place) and return the final model run."""
    p = int(tables["motor"]["pole_pairs"])
    orders = cause_orders(p, int(tables.get("ripple", {}).get("cogging_order", 0)))
    _open_loop(result, tables, orders)
    assert result.ripple_window_s is not None
    measured = _measured(result)
    ripple = tables["ripple"]
    run = run_protocol(tables, recording)
    for _ in range(ITERATIONS):
        model = _model_orders(run, result.ripple_window_s, list(orders.values()))
        for cause, order in orders.items():
            row, key = measured.get(order), CAUSE_KEYS[cause]
            simulated = model[order]["amplitude_nm"]
            if row and ripple[key] and simulated > 0:
                ripple[key] = float(ripple[key] * row["amplitude_nm"] / simulated)
        run = run_protocol(tables, recording)
    for cause, order in orders.items():
        row, key = measured.get(order), CAUSE_KEYS[cause]
        if row:
            relative = (row["amplitude_ci95"][1] - row["amplitude_nm"]) / 1.96 / row["amplitude_nm"]
            unit = {"cogging": "Nm", "flux_harmonics": "pu", "current_offset": "A",
                    "current_gain": "1"}[cause]
            name = "flux_combination_pu" if cause == "flux_harmonics" else f"ripple_{key}"
            source = (f"step-load: mechanical order {order} through the fitted model's loops"
                      + (" (|7 h7 - 5 h5|; h5 and h7 not separately)" if name ==
                         "flux_combination_pu" else "; its sign is not identified"
                         if cause.startswith("current") else ""))
            value = ripple[key] * (5.0 if name == "flux_combination_pu" else 1.0)
            result.estimates[name] = Estimate(value, value * relative, unit, source)
    return run


def validate(result: FitResult, name: str, recording: Recording,
             run: dict[str, FloatArray]) -> None:
    """NRMSE of speed and shaft torque of the fitted model against the recorded run (over the
    protocol, normalised by the recorded range); for the step-load, the ripple orders measured
    and modelled side by side."""
    t = _column(recording, SENSOR, "t_s")
    keep = t <= float(run["t_s"][-1]) + 1e-9
    t = t[keep]
    out: dict[str, Any] = {}
    for signal, field, model_field in (("speed", "speed_rad_s", "omega_rad_s"),
                                       ("torque", "torque_nm", "tm_nm")):
        measured = _column(recording, SENSOR, field)[keep]
        ok = np.isfinite(measured)
        model = np.interp(t[ok], run["t_s"], run[model_field])
        span = float(np.ptp(measured[ok])) or 1.0
        out[f"{signal}_nrmse"] = float(np.sqrt(np.mean((model - measured[ok]) ** 2)) / span)
        result.curves[f"validation_{name}_{signal}"] = {"t_s": t[ok], "measured": measured[ok],
                                                        "model": model}
    if name == "step-load" and result.ripple_window_s is not None:
        orders = [row["mechanical_order"] for row in result.ripple_orders]
        modelled = _model_orders(run, result.ripple_window_s, orders) if orders else {}
        out["ripple_orders"] = [
            {"mechanical_order": row["mechanical_order"], "measured_nm": row["amplitude_nm"],
             "model_nm": modelled[row["mechanical_order"]]["amplitude_nm"],
             "residual_nm": row["amplitude_nm"]
             - modelled[row["mechanical_order"]]["amplitude_nm"]}
            for row in result.ripple_orders]
    result.validation[name] = out
