"""The fitted motor + brake preset: the recording's stored config with the identified values in.

What the data identified replaces the stored value; what it could not (``R_s``, ``L_d``,
``L_q`` with ``i_d = 0`` and no voltages, the control tuning, the sensor) is the recording's own
configuration, named in the file's header as not identified.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import tomli_w

from bench.config.schema import PHYSICS_TABLES
from bench.fit.identify import FitResult

TABLES = PHYSICS_TABLES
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
    done = list(dict.fromkeys(done + _losses(result, tables)))
    cogging = _cogging(result, tables)
    if cogging is not None:
        tables.setdefault("ripple", {})["cogging_amplitude_nm"] = cogging
        done.append("ripple.cogging_amplitude_nm")
    motor = tables.setdefault("motor", {})
    motor["name"] = f"fitted-{motor.get('name', 'motor')}"
    motor["description"] = "identified by bench fit from recorded runs (docs/fit.md)"
    return tables, done


def _losses(result: FitResult, tables: dict[str, Any]) -> list[str]:
    """The efficiency map's loss coefficients written in (docs/fit.md): what the map cannot
    split is written as one term, the other set to 0 (the header says so)."""
    e, motor = result.estimates, tables.setdefault("motor", {})
    inverter, done = tables.setdefault("inverter", {}), []
    if "loss_resistance_ohm" in e:  # R_s + R_on, referred to T_ref with the stored alpha
        alpha = float(motor.get("copper_temperature_coefficient_per_k", 0.00393))
        reference = float(motor.get("resistance_reference_c", 20.0))
        mean_c = float(result.validation["efficiency-map"]["winding_temperature_c"])
        slope = e.get("loss_copper_alpha_r_ohm_k")  # dR/dT, when the map's temperature moved
        if slope is not None and math.isfinite(mean_c):
            motor["resistance_ohm"] = e["loss_resistance_ohm"].value - slope.value * (
                mean_c - reference)
            motor["copper_temperature_coefficient_per_k"] = slope.value / motor["resistance_ohm"]
            done.append("motor.copper_temperature_coefficient_per_k")
        else:
            at_reference = 1.0 + alpha * (mean_c - reference) if math.isfinite(mean_c) else 1.0
            motor["resistance_ohm"] = e["loss_resistance_ohm"].value / at_reference
        inverter["device_resistance_ohm"] = 0.0
        done += ["motor.resistance_ohm", "inverter.device_resistance_ohm"]
    if "loss_current_term_v" in e:
        inverter["device_threshold_v"] = max(0.0, e["loss_current_term_v"].value)
        inverter["switching_energy_j"] = 0.0
        done += ["inverter.device_threshold_v", "inverter.switching_energy_j"]
    elif "loss_device_threshold_v" in e and "loss_switching_w_per_v_a" in e:
        inverter["device_threshold_v"] = max(0.0, e["loss_device_threshold_v"].value)
        per_energy = (6.0 / math.pi) * float(inverter.get("switching_frequency_hz", 16000.0)) / (
            float(inverter.get("switching_reference_v", 48.0))
            * float(inverter.get("switching_reference_a", 100.0)))
        inverter["switching_energy_j"] = max(0.0, e["loss_switching_w_per_v_a"].value
                                             / per_energy)
        done += ["inverter.device_threshold_v", "inverter.switching_energy_j"]
    if "loss_iron_hysteresis_w" in e:
        motor["iron_hysteresis_loss_w"] = max(0.0, e["loss_iron_hysteresis_w"].value)
        done.append("motor.iron_hysteresis_loss_w")
    if "loss_iron_eddy_w" in e and "loss_viscous_friction_nm_s" in e:
        motor["iron_eddy_loss_w"] = max(0.0, e["loss_iron_eddy_w"].value)
        motor["viscous_friction_nm_s"] = max(0.0, e["loss_viscous_friction_nm_s"].value)
        done += ["motor.iron_eddy_loss_w", "motor.viscous_friction_nm_s"]
    elif "loss_friction_and_eddy_nm_s" in e:  # F + k_e in the friction, k_e = 0
        motor["iron_eddy_loss_w"] = 0.0
        motor["viscous_friction_nm_s"] = max(0.0, e["loss_friction_and_eddy_nm_s"].value)
        done += ["motor.iron_eddy_loss_w", "motor.viscous_friction_nm_s"]
    return done


def _cogging(result: FitResult, tables: dict[str, Any]) -> float | None:
    order = int(tables.get("ripple", {}).get("cogging_order", 0))
    for row in result.ripple_orders:
        if order and row["mechanical_order"] == order:
            return float(row["amplitude_nm"])
    return None


def _loss_notes(done: list[str]) -> list[str]:
    notes = []
    if "inverter.device_resistance_ohm" in done:
        notes.append("# motor.resistance_ohm carries R_s + R_on (both multiply i^2; not "
                     "separately), inverter.device_resistance_ohm = 0.")
    if "motor.resistance_ohm" in done and "motor.copper_temperature_coefficient_per_k" not in done:
        notes.append("# motor.copper_temperature_coefficient_per_k: the stored one (the map's "
                     "winding temperature hardly moved); resistance_ohm referred to T_ref with it.")
    if "inverter.switching_energy_j" in done:
        notes.append("# inverter.device_threshold_v and switching_energy_j: the map's |i| term "
                     "(split only when its bus voltage varied; else all in device_threshold_v).")
    if "motor.iron_eddy_loss_w" in done:
        notes.append("# motor.viscous_friction_nm_s and iron_eddy_loss_w: F + k_e split only "
                     "when the map separated them (else all in the friction, eddy 0).")
    return notes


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
                          else f"motor.{k}" for k in result.unidentifiable
                          if not k.startswith("loss_") and f"motor.{k}" not in done) or "none")
             + ("; control and sensor tables, the inverter's other keys." if any(
                 k.startswith("inverter.") for k in done) else
                "; control, inverter and sensor tables."),
             *([f"# Not separable by the efficiency map (the notes below): "
                f"{', '.join(k for k in result.unidentifiable if k.startswith('loss_'))}."]
               if any(k.startswith("loss_") for k in result.unidentifiable) else []),
             "# ripple.flux_h5_pu carries |7 h7 - 5 h5| / 5 with flux_h7_pu = 0: only their "
             "combination shows in the torque.", *_loss_notes(done), ""]
    return "\n".join(lines) + tomli_w.dumps(tables)
