"""An identified value with its standard error, and least squares that give both."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
Z95 = 1.959964  # two-sided 95 % of the normal distribution


@dataclass(frozen=True)
class Estimate:
    """``value`` (``unit``) with its standard error; ``source`` says from which data."""

    value: float
    stderr: float
    unit: str
    source: str

    @property
    def ci95(self) -> tuple[float, float]:
        return (self.value - Z95 * self.stderr, self.value + Z95 * self.stderr)

    def as_dict(self) -> dict[str, Any]:
        low, high = self.ci95
        return {"value": self.value, "ci95": [low, high], "stderr": self.stderr,
                "unit": self.unit, "source": self.source}


def least_squares(design: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    """Ordinary least squares ``y ~ design @ beta``: ``(beta, stderr of beta, residual std)``."""
    beta, *_ = np.linalg.lstsq(design, y, rcond=None)
    residual = y - design @ beta
    dof = max(1, y.size - design.shape[1])
    sigma = float(np.sqrt(residual @ residual / dof))
    cov = sigma**2 * np.linalg.pinv(design.T @ design)
    stderr = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return np.asarray(beta, dtype=np.float64), np.asarray(stderr, dtype=np.float64), sigma


def ratio_stderr(a: float, sa: float, b: float, sb: float) -> float:
    """Standard error of ``a / b`` for independent ``a``, ``b`` (first order)."""
    return abs(a / b) * math.hypot(sa / a if a else 0.0, sb / b if b else 0.0)
