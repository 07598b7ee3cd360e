"""Torque-ripple orders: sines at integer mechanical orders, fitted by least squares."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from bench.fit.estimate import FloatArray, least_squares


def fit_orders(t: FloatArray, y: FloatArray, speed_rad_s: float,
               orders: list[int]) -> tuple[dict[int, dict[str, float]], float]:
    """``({order: amplitude_nm, stderr_nm, phase_rad}, residual RMS)`` of
    ``y = c0 + c1 t + sum A_k cos(k w (t - t0) + phase_k)`` at the mean mechanical speed ``w``."""
    theta = speed_rad_s * (t - t[0])
    columns = [np.ones(t.size), t - t.mean()]
    for k in orders:
        columns += [np.cos(k * theta), np.sin(k * theta)]
    beta, se, sigma = least_squares(np.column_stack(columns), y)
    out: dict[int, dict[str, float]] = {}
    for j, k in enumerate(orders):
        c, s = float(beta[2 + 2 * j]), float(beta[3 + 2 * j])
        out[k] = {"amplitude_nm": math.hypot(c, s),
                  "stderr_nm": float(math.hypot(se[2 + 2 * j], se[3 + 2 * j]) / math.sqrt(2)),
                  "phase_rad": math.atan2(-s, c), "mean_nm": float(beta[0])}
    return out, sigma


def order_row(k: int, p: int, speed_rad_s: float, fit: dict[str, float]) -> dict[str, Any]:
    """One reported ripple order (the JSON's ``ripple_orders[]``)."""
    a, se = fit["amplitude_nm"], fit["stderr_nm"]
    return {"mechanical_order": k, "electrical_order": k / p,
            "frequency_hz": k * speed_rad_s / (2 * math.pi), "amplitude_nm": a,
            "amplitude_ci95": [a - 1.96 * se, a + 1.96 * se], "phase_rad": fit["phase_rad"]}
