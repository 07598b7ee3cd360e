"""The fitted motor + brake preset: the recording's stored config with the identified values in.

What the data identified replaces the stored value; what it could not (``R_s``, ``L_d``,
``L_q`` with ``i_d = 0`` and no voltages, the control tuning, the sensor) is the recording's own
configuration, named in the file's header as not identified.
"""

from __future__ import annotations

import copy
from typing import Any

import tomli_w

from bench.fit.identify import FitResult

TABLES = ("motor", "inverter", "control", "ripple", "mechanics", "brake", "sensor")
IDENTIFIED = {  # estimate -> (table, key)
    "flux_linkage_wb": ("motor", "flux_linkage_wb"),
    "rotor_inertia_kg_m2": ("motor", "inertia_kg_m2"),
    "viscous_friction_nm_s": ("motor", "viscous_friction_nm_s"),
    "load_inertia_kg_m2": ("mechanics", "load_inertia_kg_m2"),
    "drag_torque_nm": ("mechanics", "drag_torque_nm"),
    "brake_rated_torque_nm": ("brake", "rated_torque_nm"),
    "brake_saturation_current_a": ("brake", "saturation_current_a"),
    "brake_hysteresis_nm": ("brake", "hysteresis_nm"),
}


def fitted_tables(result: FitResult) -> tuple[dict[str, Any], list[str]]:
    """``(tables, identified keys)``: the motor/brake tables with the estimates written in."""
    tables = {k: copy.deepcopy(v) for k, v in result.config.items() if k in TABLES}
    done: list[str] = []
    for name, (table, key) in IDENTIFIED.items():
        estimate = result.estimates.get(name)
        if estimate is None:
            continue
        value = max(estimate.value, 0.0) if key != "flux_linkage_wb" else estimate.value
        tables.setdefault(table, {})[key] = float(value)
        done.append(f"{table}.{key}")
    cogging = _cogging(result, tables)
    if cogging is not None:
        tables.setdefault("ripple", {})["cogging_amplitude_nm"] = cogging
        done.append("ripple.cogging_amplitude_nm")
    motor = tables.setdefault("motor", {})
    motor["name"] = f"fitted-{motor.get('name', 'motor')}"
    motor["description"] = "identified by bench fit from recorded runs (docs/fit.md)"
    return tables, done


def _cogging(result: FitResult, tables: dict[str, Any]) -> float | None:
    order = int(tables.get("ripple", {}).get("cogging_order", 0))
    for row in result.ripple_orders:
        if order and row["mechanical_order"] == order:
            return float(row["amplitude_nm"])
    return None


def fitted_preset(result: FitResult, tables: dict[str, Any] | None = None,
                  done: list[str] | None = None) -> str:
    """The preset as TOML text, its header naming what was identified and what was not."""
    if tables is None or done is None:
        tables, done = fitted_tables(result)
    lines = ["# Fitted by `bench fit` from: " + ", ".join(sorted(result.recordings)) + ".",
             "# Identified (docs/fit.md, with confidence intervals in its JSON): "
             + ", ".join(done) + ".",
             "# Not identified (the recordings' own configuration, kept as it was): "
             + (", ".join(k.replace("sensor_", "sensor.") if k.startswith("sensor_")
                          else f"motor.{k}" for k in result.unidentifiable) or "none")
             + "; control, inverter and sensor tables.",
             "# ripple.flux_h5_pu carries |7 h7 - 5 h5| / 5 with flux_h7_pu = 0: only their "
             "combination shows in the torque.", ""]
    return "\n".join(lines) + tomli_w.dumps(tables)
