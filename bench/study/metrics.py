"""The metric names of each point kind and the flattening of nested results into them."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

SIGNAL_FIELDS = ("rms_without", "rms_with", "rms_growth_pct")


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, float]:
    """Numeric leaves of a nested dict as ``{"a.b.c": float}`` (None -> NaN, bools -> 0/1)."""
    flat: dict[str, float] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + "."))
        elif value is None:
            flat[name] = math.nan
        elif isinstance(value, bool | int | float | np.number):
            flat[name] = float(value)
    return flat


def metric_names(run: str) -> list[str]:
    """Every metric a point of ``run`` stores (from a tiny run of the same code)."""
    from bench.analysis.step_load import step_load_metrics
    from sim.vehicle import SIGNALS

    if run == "vibration":
        names = [f"{s}.{f}" for s in SIGNALS for f in
                 (*SIGNAL_FIELDS, "peak_growth_pct", "peak_growth_pct.early",
                  "peak_growth_pct.late")]
        names += [f"road_holding.{w}.{k}" for w in ("without", "with")
                  for k in ("ft_std_over_static", "unloaded_fraction", "min_wheel_load_n")]
        names += ["road_holding.static_load_n", "comfort.weighted_rms_without_m_s2",
                  "comfort.weighted_rms_with_m_s2", "comfort.growth_pct"]
        names += [f"psd.{s}.peak_hz_{w}" for s in ("z1dd", "z2dd") for w in ("without", "with")]
        return [*names, "road.rms_m", "torque.mean_nm", "torque.min_nm", "torque.max_nm",
                "torque.fe_rms_n"]
    t = np.linspace(0.0, 2.0, 201)
    names = list(flatten(step_load_metrics(t, t, t, step_time_s=1.0, speed_reference_rad_s=1.0,
                                           load_torque_nm=1.0)))
    return [*names, "passed", "ticks"] if run == "bench" else names
