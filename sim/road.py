"""ISO 8608 random road profiles: the filtered white noise of the paper's eq. (6), band-limited,
and a spatial-domain sum of harmonics for comparison.

Conventions (docs/vibration.md):

* ISO 8608 displacement PSD, one-sided, in spatial frequency ``n`` (cycles/m):
  ``Gd(n) = Gd(n0) (n / n0)^-2`` with ``n0 = 0.1`` cycles/m; ``Gd(n0)`` is the class's geometric
  mean, 16e-6 m^3 for class A and four times more per class up to H.
* Eq. (6), with the usual coefficients: ``q' = -2 pi n_min u q + 2 pi n0 sqrt(Gd(n0) u) w(t)``.
  ``w`` has a **one-sided** PSD of 1 (two-sided 1/2): its held samples would have variance
  ``1 / (2 dt)``, not ``1 / dt``. With unit two-sided noise the profile has twice the ISO PSD.
* Band limit: ``q`` feeds a second-order Butterworth low-pass at ``n_max`` (default 10 cycles/m,
  ISO's upper limit) so the road velocity has a finite variance; without it ``c1 zr'`` makes the
  tyre force and wheel acceleration white and their RMS grows with the sample rate.
* The shaping filter is discretised exactly (Van Loan), so the samples are exact samples of the
  continuous process for any ``dt``. Every random number comes from
  ``numpy.random.default_rng(seed)``; the same seed gives the same road.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.fft import irfft, next_fast_len
from scipy.linalg import solve_continuous_lyapunov

from sim.lti import covariance_root, discretize_noise, propagate
from sim.road_classes import N0_CYCLES_M, RoadClass, road_class

FloatArray = NDArray[np.float64]

N_MIN_CYCLES_M = 0.011  # lower cut-off of eq. (6) (n00)
N_MAX_CYCLES_M = 10.0  # band limit: ISO 8608's upper spatial frequency
NOISE_INTENSITY = 0.5  # two-sided PSD of w(t): one-sided 1, the convention that matches ISO

RoadMethod = Literal["filtered", "harmonics"]


@dataclass(frozen=True)
class ShapingFilter:
    """The continuous road model ``x' = F x + L w``, ``zr = C x``, ``zr' = C_rate x``, driven by
    white noise ``w`` of two-sided PSD ``intensity``. States: ``q`` of eq. (6), then (when
    band-limited) the low-pass output ``zr`` and its rate."""

    f: FloatArray
    l: FloatArray  # noqa: E741 - the usual name of the noise input matrix
    c: FloatArray
    c_rate: FloatArray | None  # None when the road is not band-limited (zr' is then white)
    intensity: float

    def stationary_covariance(self) -> FloatArray:
        """Covariance of the state in the stationary regime (continuous Lyapunov equation)."""
        q = self.intensity * np.outer(self.l, self.l)
        return solve_continuous_lyapunov(self.f, -q)


def shaping_filter(
    road: str | RoadClass,
    speed_m_s: float,
    n_min: float = N_MIN_CYCLES_M,
    n_max: float | None = N_MAX_CYCLES_M,
) -> ShapingFilter:
    """The eq. (6) shaping filter at ``speed_m_s``, with the Butterworth band limit ``n_max``
    (cycles/m; ``None`` for the bare eq. 6)."""
    cls = road_class(road)
    _check_band(speed_m_s, n_min, n_max)
    a = 2.0 * math.pi * n_min * speed_m_s
    b = 2.0 * math.pi * N0_CYCLES_M * math.sqrt(cls.gd_n0_m3 * speed_m_s)
    if n_max is None:
        return ShapingFilter(
            f=np.array([[-a]]), l=np.array([b]), c=np.array([1.0]), c_rate=None,
            intensity=NOISE_INTENSITY,
        )
    wc = 2.0 * math.pi * n_max * speed_m_s
    f = np.array(
        [
            [-a, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [wc**2, -(wc**2), -math.sqrt(2.0) * wc],
        ]
    )
    return ShapingFilter(
        f=f,
        l=np.array([b, 0.0, 0.0]),
        c=np.array([0.0, 1.0, 0.0]),
        c_rate=np.array([0.0, 0.0, 1.0]),
        intensity=NOISE_INTENSITY,
    )


def generated_psd(
    road: str | RoadClass,
    n_cycles_m: FloatArray | float,
    n_min: float = N_MIN_CYCLES_M,
    n_max: float | None = N_MAX_CYCLES_M,
) -> FloatArray:
    """One-sided PSD (m^3) of the filtered road: ISO's ``Gd(n)`` with the eq. (6) flattening
    below ``n_min`` and the Butterworth roll-off above ``n_max``."""
    cls = road_class(road)
    n = np.asarray(n_cycles_m, dtype=np.float64)
    g = cls.gd_n0_m3 * N0_CYCLES_M**2 / (n**2 + n_min**2)
    if n_max is not None:
        g = g / (1.0 + (n / n_max) ** 4)
    return g


def iso8608(
    road_class: str | RoadClass,
    speed: float,
    duration: float,
    dt: float,
    seed: int = 0,
    *,
    method: RoadMethod = "filtered",
    n_min: float = N_MIN_CYCLES_M,
    n_max: float | None = N_MAX_CYCLES_M,
    stationary_start: bool = False,
) -> tuple[FloatArray, FloatArray]:
    """An ISO 8608 road profile seen by a vehicle at ``speed`` m/s: ``(t, zr)`` in s and m,
    ``round(duration / dt) + 1`` samples from ``t = 0``.

    ``method="filtered"`` (default) is eq. (6) with the band limit ``n_max`` (``None``: none),
    started at rest (``zr = 0``, like a Simulink integrator) unless ``stationary_start``.
    ``method="harmonics"`` sums cosines over ``n_min..n_max`` with ISO amplitudes and uniform
    random phases, evaluated on the spatial grid by an inverse FFT. Seeded by ``seed``
    (``numpy.random.default_rng``).
    """
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"road time step dt must be positive, got {dt}")
    if not (duration >= dt and math.isfinite(duration)):
        raise ValueError(f"road duration must be at least one time step, got {duration}")
    n_samples = round(duration / dt) + 1
    t = np.arange(n_samples, dtype=np.float64) * dt
    zr = road_samples(
        road_class, speed, n_samples, dt, seed,
        method=method, n_min=n_min, n_max=n_max, stationary_start=stationary_start,
    )
    return t, zr


def road_samples(
    road: str | RoadClass,
    speed: float,
    n_samples: int,
    dt: float,
    seed: int = 0,
    *,
    method: RoadMethod = "filtered",
    n_min: float = N_MIN_CYCLES_M,
    n_max: float | None = N_MAX_CYCLES_M,
    stationary_start: bool = False,
) -> FloatArray:
    """``n_samples`` road heights (m) at step ``dt``; see :func:`iso8608` for the options."""
    cls = road_class(road)
    _check_band(speed, n_min, n_max)
    if n_samples < 2:
        raise ValueError(f"a road needs at least 2 samples, got {n_samples}")
    rng = np.random.default_rng(seed)
    if method == "filtered":
        return _filtered(cls, speed, n_samples, dt, rng, n_min, n_max, stationary_start)
    if method == "harmonics":
        return _harmonics(cls, speed, n_samples, dt, rng, n_min, n_max)
    raise ValueError(f"road method must be 'filtered' or 'harmonics', got {method!r}")


def _check_band(speed: float, n_min: float, n_max: float | None) -> None:
    if not (speed > 0 and math.isfinite(speed)):
        raise ValueError(f"road speed must be positive, got {speed} m/s")
    if not n_min > 0:
        raise ValueError(f"road n_min must be positive, got {n_min} cycles/m")
    if n_max is not None and not n_max > n_min:
        raise ValueError(f"road n_max ({n_max}) must exceed n_min ({n_min}) cycles/m")


def _filtered(
    cls: RoadClass,
    speed: float,
    n_samples: int,
    dt: float,
    rng: np.random.Generator,
    n_min: float,
    n_max: float | None,
    stationary_start: bool,
) -> FloatArray:
    sf = shaping_filter(cls, speed, n_min, n_max)
    n = sf.f.shape[0]
    x0 = np.zeros(n)
    if stationary_start:
        x0 = covariance_root(sf.stationary_covariance()) @ rng.standard_normal(n)
    phi, q = discretize_noise(sf.f, sf.l, sf.intensity, dt)
    xi = rng.standard_normal((n_samples, n))
    x = propagate(phi, covariance_root(q), None, xi, x0)
    return x @ sf.c


def _harmonics(
    cls: RoadClass,
    speed: float,
    n_samples: int,
    dt: float,
    rng: np.random.Generator,
    n_min: float,
    n_max: float | None,
) -> FloatArray:
    dx = speed * dt
    size = next_fast_len(n_samples)  # the profile is one period of this many samples
    dn = 1.0 / (size * dx)
    k = np.arange(1, (size + 1) // 2)  # below Nyquist
    n = k * dn
    upper = math.inf if n_max is None else n_max
    keep = (n >= n_min) & (n <= upper)
    amplitude = np.where(keep, np.sqrt(2.0 * cls.psd(n) * dn), 0.0)
    phase = rng.uniform(0.0, 2.0 * math.pi, size=k.size)
    spectrum = np.zeros(size // 2 + 1, dtype=np.complex128)
    spectrum[k] = 0.5 * size * amplitude * np.exp(1j * phase)
    return irfft(spectrum, n=size)[:n_samples]
