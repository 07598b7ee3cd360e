"""The fitted model run on the recorded step-load: the ripple causes that reproduce the
measured orders through the drive's own loops, and the validation (NRMSE, orders side by side).

The measured orders are the air-gap torque's in closed loop: the drive's speed loop reacts to
the ripple (by +6-8 % at 382 Hz and 764 Hz on the paper's bench), so the cause amplitudes are
found by running the fitted model and scaling each cause until its order matches (a fixed
point, linear in each cause), starting from the open-loop relations of ``sim.ripple``.
Only ``|7 h7 - 5 h5|`` is identifiable from the 6th electrical order: it is written as
``flux_h5_pu`` with ``flux_h7_pu = 0``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from bench.config.schema import Config
from bench.fit.estimate import Estimate, FloatArray
from bench.fit.identify import SENSOR, FitResult, _column
from bench.fit.orders import fit_orders
from bench.recording import read_recording
from sim.step_load import simulate_step_load
from sim.world import WorldParameters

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


def run_protocol(tables: dict[str, Any], protocol: dict[str, Any]) -> dict[str, FloatArray]:
    """The fitted model on the recorded step-load's protocol (pure model, ideal load)."""
    return simulate_step_load(world_of(tables), float(protocol.get("speed_reference_rad_s", 100)),
                              float(protocol.get("load_torque_nm", 100.0)),
                              float(protocol.get("step_time_s", 1.5)),
                              float(protocol.get("duration_s", 5.0)))


def _model_orders(run: dict[str, FloatArray], window: tuple[float, float],
                  orders: list[int]) -> dict[int, dict[str, float]]:
    keep = (run["t_s"] >= window[0]) & (run["t_s"] < window[1])
    w = float(np.mean(run["omega_rad_s"][keep]))
    return fit_orders(run["t_s"][keep], run["te_nm"][keep], w, orders)[0]


def fit_ripple_causes(result: FitResult, tables: dict[str, Any],
                      protocol: dict[str, Any]) -> dict[str, FloatArray]:
    """Write the ripple causes into ``tables`` (in place) and return the final model run."""
    p = int(tables["motor"]["pole_pairs"])
    orders = cause_orders(p, int(tables.get("ripple", {}).get("cogging_order", 0)))
    _open_loop(result, tables, orders)
    assert result.ripple_window_s is not None
    measured = _measured(result)
    ripple = tables["ripple"]
    run = run_protocol(tables, protocol)
    for _ in range(ITERATIONS):
        model = _model_orders(run, result.ripple_window_s, list(orders.values()))
        for cause, order in orders.items():
            row, key = measured.get(order), CAUSE_KEYS[cause]
            simulated = model[order]["amplitude_nm"]
            if row and ripple[key] and simulated > 0:
                ripple[key] = float(ripple[key] * row["amplitude_nm"] / simulated)
        run = run_protocol(tables, protocol)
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


def validate(result: FitResult, run: dict[str, FloatArray], step_load_path: str) -> None:
    """NRMSE of speed and shaft torque against the recorded run (over the protocol, normalised
    by the recorded range), and the ripple orders measured and modelled side by side."""
    recording = read_recording(Path(step_load_path), warn=False)
    t = _column(recording, SENSOR, "t_s")
    duration = float(run["t_s"][-1])
    keep = t <= duration + 1e-9
    t = t[keep]
    out: dict[str, Any] = {}
    for name, field, model_field in (("speed", "speed_rad_s", "omega_rad_s"),
                                     ("torque", "torque_nm", "tm_nm")):
        measured = _column(recording, SENSOR, field)[keep]
        ok = np.isfinite(measured)
        model = np.interp(t[ok], run["t_s"], run[model_field])
        span = float(np.ptp(measured[ok])) or 1.0
        out[f"{name}_nrmse"] = float(np.sqrt(np.mean((model - measured[ok]) ** 2)) / span)
        result.curves[f"validation_{name}"] = {"t_s": t[ok], "measured": measured[ok],
                                               "model": model}
    assert result.ripple_window_s is not None
    orders = [row["mechanical_order"] for row in result.ripple_orders]
    modelled = _model_orders(run, result.ripple_window_s, orders) if orders else {}
    out["ripple_orders"] = [
        {"mechanical_order": row["mechanical_order"], "measured_nm": row["amplitude_nm"],
         "model_nm": modelled[row["mechanical_order"]]["amplitude_nm"],
         "residual_nm": row["amplitude_nm"] - modelled[row["mechanical_order"]]["amplitude_nm"]}
        for row in result.ripple_orders]
    result.validation = out
