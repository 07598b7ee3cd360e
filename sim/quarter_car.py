"""The quarter car with an in-wheel motor, eq. (1)-(5) of the paper.

Unsprung mass ``m1 + m3`` (wheel plus motor) on the tyre (``k1``, ``c1``), sprung mass ``m2`` on
the suspension (``k2``, ``c2``). Displacements are positive upwards from static equilibrium;
``+Fe`` (``= Te / r``, eq. 5) pushes the wheel down. ``Ft = k1 (z1 - zr) + c1 (z1' - zr')`` is the
dynamic tyre force (eq. 3, no static weight; the wheel unloads when ``Ft`` reaches the static
load), ``Fn = k2 (z1 - z2) + c2 (z1' - z2')`` the force into the body (eq. 4).

:func:`simulate` starts from rest (zero state) and discretises exactly (matrix exponential) with
both inputs, road ``zr`` and force ``Fe``, linear between samples (first-order hold); the road
velocity is then the constant slope on each interval, and at a sample instant the outputs that
depend on it (``z1dd``, ``ft``) use the mean of the two adjacent slopes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim.lti import discretize_first_order_hold, propagate_outputs
from sim.vehicle import SIGNALS as SIGNALS  # the outputs' names and units, re-exported
from sim.vehicle import UNITS as UNITS
from sim.vehicle import QuarterCarParams  # the model's parameters (Table 2)

FloatArray = NDArray[np.float64]

STATES: tuple[str, ...] = ("z1", "z2", "z1d", "z2d")


@dataclass(frozen=True)
class StateSpace:
    """``x' = A x + B u + B_rate u'``, ``y = C x + D u + D_rate u'`` with ``x = (z1, z2, z1d,
    z2d)``, ``u = (zr, Fe)`` and ``y`` the :data:`SIGNALS` in order."""

    a: FloatArray
    b: FloatArray
    b_rate: FloatArray
    c: FloatArray
    d: FloatArray
    d_rate: FloatArray


def state_space(p: QuarterCarParams) -> StateSpace:
    """The continuous-time matrices of eq. (1)-(4)."""
    mu, m2 = p.unsprung_mass, p.m2
    a = np.array(
        [
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [-(p.k1 + p.k2) / mu, p.k2 / mu, -(p.c1 + p.c2) / mu, p.c2 / mu],
            [p.k2 / m2, -p.k2 / m2, p.c2 / m2, -p.c2 / m2],
        ]
    )
    b = np.array([[0.0, 0.0], [0.0, 0.0], [p.k1 / mu, -1.0 / mu], [0.0, 0.0]])
    b_rate = np.array([[0.0, 0.0], [0.0, 0.0], [p.c1 / mu, 0.0], [0.0, 0.0]])
    fn_row = [p.k2, -p.k2, p.c2, -p.c2]
    ft_row = [p.k1, 0.0, p.c1, 0.0]
    eye = np.eye(4)
    c = np.vstack([fn_row, ft_row, a[2], a[3], eye[2], eye[3], eye[0], eye[1]])
    d = np.zeros((8, 2))
    d[1] = [-p.k1, 0.0]
    d[2] = b[2]
    d_rate = np.zeros((8, 2))
    d_rate[1] = [-p.c1, 0.0]
    d_rate[2] = b_rate[2]
    return StateSpace(a, b, b_rate, c, d, d_rate)


@dataclass(frozen=True)
class Mode:
    """One vibration mode: undamped natural frequency, damping ratio, and the eigenvalue."""

    frequency_hz: float
    damping_ratio: float
    damped_frequency_hz: float
    eigenvalue: complex

    def as_dict(self) -> dict[str, float]:
        return {
            "frequency_hz": self.frequency_hz,
            "damping_ratio": self.damping_ratio,
            "damped_frequency_hz": self.damped_frequency_hz,
        }


def modes(p: QuarterCarParams) -> tuple[Mode, ...]:
    """Body and wheel-hop modes from the eigenvalues of the system matrix, lowest first (an
    overdamped mode appears as two real eigenvalues, each with damping ratio 1)."""
    eig = np.linalg.eigvals(state_space(p).a)
    eig = eig[np.imag(eig) >= 0]  # one of each conjugate pair
    found = [
        Mode(
            frequency_hz=float(abs(lam)) / (2 * math.pi),
            damping_ratio=float(-lam.real / abs(lam)),
            damped_frequency_hz=float(abs(lam.imag)) / (2 * math.pi),
            eigenvalue=complex(lam),
        )
        for lam in eig
    ]
    return tuple(sorted(found, key=lambda m: m.frequency_hz))


def frequency_response(
    p: QuarterCarParams, frequency_hz: ArrayLike, source: Literal["fe", "zr"] = "fe"
) -> dict[str, NDArray[np.complex128]]:
    """Steady-state complex gain of every output (per N of ``Fe``, or per m of ``zr``) at each
    frequency: ``y / u = C (jw - A)^-1 (B + jw B_rate) + D + jw D_rate``."""
    ss = state_space(p)
    col = {"fe": 1, "zr": 0}[source]
    f = np.atleast_1d(np.asarray(frequency_hz, dtype=np.float64))
    out = np.empty((8, f.size), dtype=np.complex128)
    eye = np.eye(4)
    for i, fi in enumerate(f):
        jw = 2j * math.pi * fi
        x = np.linalg.solve(jw * eye - ss.a, ss.b[:, col] + jw * ss.b_rate[:, col])
        out[:, i] = ss.c @ x + ss.d[:, col] + jw * ss.d_rate[:, col]
    return {name: out[k] for k, name in enumerate(SIGNALS)}


@dataclass(frozen=True)
class QuarterCarResponse:
    """The simulated outputs, one sample per input sample (SI units, see :data:`UNITS`)."""

    t: FloatArray
    zr: FloatArray
    fe: FloatArray
    z1: FloatArray
    z2: FloatArray
    z1d: FloatArray
    z2d: FloatArray
    z1dd: FloatArray
    z2dd: FloatArray
    ft: FloatArray
    fn: FloatArray

    def signal(self, name: str) -> FloatArray:
        """One of :data:`SIGNALS` by name."""
        if name not in SIGNALS:
            raise KeyError(f"unknown quarter car signal {name!r}; known: {', '.join(SIGNALS)}")
        return getattr(self, name)

    def signals(self) -> dict[str, FloatArray]:
        """The eight outputs of Figs. 9-16 by name."""
        return {name: getattr(self, name) for name in SIGNALS}


def uniform_step(t: FloatArray) -> float:
    """The constant step of a time vector; ``ValueError`` if it is not uniform."""
    if t.ndim != 1 or t.size < 2:
        raise ValueError("time vector must be 1-D with at least 2 samples")
    steps = np.diff(t)
    dt = float(steps.mean())
    if not (dt > 0 and np.all(np.abs(steps - dt) <= 1e-6 * dt)):
        raise ValueError("time vector must be increasing with a uniform step")
    return dt


def simulate(
    params: QuarterCarParams, t: ArrayLike, zr: ArrayLike, fe: ArrayLike | float = 0.0
) -> QuarterCarResponse:
    """Response of eq. (1)-(4) from rest to the road ``zr`` (m) and the motor force ``fe`` (N,
    ``+`` pushes the wheel down; a scalar is held constant), both sampled at ``t`` (uniform)."""
    tt = np.asarray(t, dtype=np.float64)
    dt = uniform_step(tt)
    n = tt.size
    road = np.broadcast_to(np.asarray(zr, dtype=np.float64), (n,)).copy()
    force = np.broadcast_to(np.asarray(fe, dtype=np.float64), (n,)).copy()
    if not (np.all(np.isfinite(road)) and np.all(np.isfinite(force))):
        raise ValueError("road and force inputs must be finite")
    ss = state_space(params)
    phi, g0, g1 = discretize_first_order_hold(ss.a, ss.b, ss.b_rate, dt)
    u = np.column_stack([road, force])
    y = propagate_outputs(phi, g0, g1, ss.c, ss.d, ss.d_rate, u, dt)
    out = {name: y[k] for k, name in enumerate(SIGNALS)}
    return QuarterCarResponse(t=tt, zr=road, fe=force, **out)
