"""The paper's two vibration scenarios (§6.2) and the metrics that compare them.

* "without ripple": the motor mass ``m3`` in the unsprung mass, the road the only input.
* "with ripple": the same car on the same seeded road, plus ``Fe = Te / r`` (eq. 5) from a torque
  trace: the full torque by default, or its ripple alone (``ripple_only``: :func:`torque_ripple`,
  the torque minus its centred 50 ms moving mean, so neither the load level nor the load step).

:func:`compare` takes ``(t, torque_nm)`` arrays and returns a plain JSON-able dict (the shape of
``bench replay``'s JSON): ``signals.<name>.rms_without / rms_with / rms_growth_pct /
peak_growth_pct{centre: %}`` for fn, ft, z1dd, z2dd, z1d, z2d, z1, z2, plus ``road``,
``road_holding``, ``comfort``, ``psd`` and ``vehicle``. Definitions: docs/vibration.md.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim.comfort import weighted_rms
from sim.quarter_car import (
    SIGNALS,
    UNITS,
    QuarterCarParams,
    QuarterCarResponse,
    modes,
    simulate,
    uniform_step,
)
from sim.road import N_MAX_CYCLES_M, N_MIN_CYCLES_M, RoadMethod, road_samples
from sim.road_classes import road_class
from sim.spectrum import welch

FloatArray = NDArray[np.float64]

DEFAULT_CENTRES_S: tuple[float, ...] = (0.1, 1.7)  # where the paper quotes peak growth
DEFAULT_HALF_WIDTH_S = 0.1  # a window is [centre - half width, centre + half width]
PSD_SEGMENT_S = 2.0  # Welch segment length (0.5 Hz resolution)
RIPPLE_WINDOW_S = 0.05  # "the ripple": minus the centred 50 ms moving mean (> 3 periods of 63.7 Hz)


@dataclass(frozen=True)
class RoadSpec:
    """Which road both scenarios drive on (see :func:`sim.road.iso8608`); seeded by ``seed``."""

    road_class: str = "B"
    speed_m_s: float = 30.0
    seed: int = 0
    method: RoadMethod = "filtered"
    n_min: float = N_MIN_CYCLES_M
    n_max: float | None = N_MAX_CYCLES_M
    stationary_start: bool = False

    def samples(self, n_samples: int, dt: float) -> FloatArray:
        return road_samples(
            self.road_class, self.speed_m_s, n_samples, dt, self.seed, method=self.method,
            n_min=self.n_min, n_max=self.n_max, stationary_start=self.stationary_start,
        )


@dataclass(frozen=True)
class Scenarios:
    """Both runs on one road: the inputs and the two responses."""

    params: QuarterCarParams
    road: RoadSpec
    t: FloatArray
    torque_nm: FloatArray
    fe: FloatArray
    ripple_only: bool
    resampled: bool
    without: QuarterCarResponse
    with_ripple: QuarterCarResponse

    @property
    def zr(self) -> FloatArray:
        return self.without.zr


def torque_ripple(torque_nm: ArrayLike, dt: float,
                  window_s: float = RIPPLE_WINDOW_S) -> FloatArray:
    """The project's one definition of "the ripple" of a uniformly sampled torque trace (step
    ``dt``): the torque minus its centred moving mean over ``window_s`` (an odd number of samples;
    within half a window of an end, over the samples there are), so the load level, the load
    step and the speed ramp's torque are gone and the fluctuation stays: a sinusoid of frequency
    f with gain ``1 - sinc(f window_s)`` (1 within ``1 / (pi f window_s)``: 11 % from 60 Hz up),
    slower changes removed (docs/vibration.md). ``ValueError`` for a non-positive ``dt`` or
    ``window_s``."""
    if not (dt > 0 and window_s > 0):
        raise ValueError(f"the ripple needs dt > 0 and window_s > 0, got {dt}, {window_s}")
    te = np.asarray(torque_nm, dtype=np.float64)
    half = max(0, round(window_s / dt / 2.0))
    index = np.arange(te.size)
    lo, hi = np.maximum(index - half, 0), np.minimum(index + half + 1, te.size)
    total = np.concatenate(([0.0], np.cumsum(te)))
    return te - (total[hi] - total[lo]) / (hi - lo)


def excitation_force(torque_nm: ArrayLike, r: float, ripple_only: bool = False,
                     dt: float | None = None) -> FloatArray:
    """``Fe = Te / r`` (eq. 5) in N; ``ripple_only``: of :func:`torque_ripple` (needs ``dt``)."""
    te = np.asarray(torque_nm, dtype=np.float64)
    if ripple_only:
        if dt is None:
            raise ValueError("ripple_only needs the trace's time step dt")
        te = torque_ripple(te, dt)
    return te / r


def without_ripple(params: QuarterCarParams, t: ArrayLike, zr: ArrayLike) -> QuarterCarResponse:
    """Scenario 1: the road alone (the motor only as mass ``m3`` on the wheel)."""
    return simulate(params, t, zr, 0.0)


def with_ripple(
    params: QuarterCarParams,
    t: ArrayLike,
    zr: ArrayLike,
    torque_nm: ArrayLike,
    ripple_only: bool = False,
) -> QuarterCarResponse:
    """Scenario 2: the road plus the motor force ``Fe = Te / r``."""
    dt = uniform_step(np.asarray(t, dtype=np.float64)) if ripple_only else None
    return simulate(params, t, zr, excitation_force(torque_nm, params.r, ripple_only, dt))


def uniform_trace(t: ArrayLike, values: ArrayLike) -> tuple[FloatArray, FloatArray, bool]:
    """``(t, values, resampled)`` on a uniform grid: unchanged when ``t`` is uniform, else linearly
    interpolated at the median step. ``ValueError`` for fewer than 2 samples, non-finite values
    or a time vector that does not increase."""
    tt = np.asarray(t, dtype=np.float64)
    vv = np.asarray(values, dtype=np.float64)
    if tt.ndim != 1 or vv.shape != tt.shape:
        raise ValueError("time and torque must be 1-D arrays of the same length")
    if tt.size < 2:
        raise ValueError(f"a torque trace needs at least 2 samples, got {tt.size}")
    if not (np.all(np.isfinite(tt)) and np.all(np.isfinite(vv))):
        raise ValueError("time and torque must be finite (no NaN or inf)")
    steps = np.diff(tt)
    if np.any(steps <= 0):
        raise ValueError("time must be strictly increasing")
    try:
        uniform_step(tt)
        return tt, vv, False
    except ValueError:
        return (*resample_uniform(tt, vv, float(np.median(steps))), True)


def resample_uniform(
    t: FloatArray, values: FloatArray, step: float
) -> tuple[FloatArray, FloatArray]:
    """``(grid, values on it)``: a uniform grid of ``step`` from ``t[0]`` to ``t[-1]``, values
    linearly interpolated (first-order hold, as the quarter car's discretisation assumes)."""
    n = math.floor((t[-1] - t[0]) / step + 1e-9) + 1
    grid = t[0] + np.arange(n) * step
    return grid, np.interp(grid, t, values)


def run_scenarios(
    params: QuarterCarParams,
    t: ArrayLike,
    torque_nm: ArrayLike,
    road: RoadSpec | None = None,
    ripple_only: bool = False,
) -> Scenarios:
    """Run both scenarios over the torque trace's time base (the road starts at ``t[0]``)."""
    spec = road or RoadSpec()
    tt, te, resampled = uniform_trace(t, torque_nm)
    dt = uniform_step(tt)
    zr = spec.samples(tt.size, dt)
    fe = excitation_force(te, params.r, ripple_only, dt)
    return Scenarios(
        params=params, road=spec, t=tt, torque_nm=te, fe=fe, ripple_only=ripple_only,
        resampled=resampled,
        without=simulate(params, tt, zr, 0.0),
        with_ripple=simulate(params, tt, zr, fe),
    )


def rms(y: ArrayLike) -> float:
    """Root mean square (about zero, not the mean)."""
    a = np.asarray(y, dtype=np.float64)
    return float(np.sqrt(np.mean(a**2)))


def growth_pct(without: float | None, with_: float | None) -> float | None:
    """``100 (with - without) / without``; ``None`` when undefined."""
    if without is None or with_ is None or without == 0 or not math.isfinite(without):
        return None
    return 100.0 * (with_ - without) / without


def window_peak(t: FloatArray, y: FloatArray, centre: float, half_width: float) -> float | None:
    """Largest ``|y|`` with ``|t - centre| <= half_width``; ``None`` if no sample falls there."""
    inside = np.abs(t - centre) <= half_width + 1e-12
    if not np.any(inside):
        return None
    return float(np.max(np.abs(y[inside])))


def peak_growth_pct(
    t: FloatArray,
    without: FloatArray,
    with_: FloatArray,
    centres: tuple[float, ...] = DEFAULT_CENTRES_S,
    half_width: float = DEFAULT_HALF_WIDTH_S,
) -> dict[str, float | None]:
    """Growth in % of the window peak, keyed by the centre time formatted like ``"0.1"``."""
    return {
        f"{c:g}": growth_pct(window_peak(t, without, c, half_width),
                             window_peak(t, with_, c, half_width))
        for c in centres
    }


def acceleration_psd(
    response: QuarterCarResponse, segment_s: float = PSD_SEGMENT_S
) -> dict[str, tuple[FloatArray, FloatArray]]:
    """One-sided Welch PSD ((m/s^2)^2/Hz) of wheel (``z1dd``) and body (``z2dd``) acceleration:
    ``{name: (frequency_hz, psd)}``, Hann segments of ``segment_s`` (or the whole record)."""
    dt = uniform_step(response.t)
    nperseg = min(response.t.size, max(8, round(segment_s / dt)))
    return {
        name: welch(response.signal(name), fs=1.0 / dt, nperseg=nperseg)
        for name in ("z1dd", "z2dd")
    }


def road_holding(response: QuarterCarResponse, params: QuarterCarParams) -> dict[str, float]:
    """Std of ``Ft`` over the static wheel load, the fraction of samples where the wheel unloads
    (``Ft >= static load``) and the smallest tyre load ``static - max(Ft)`` in N."""
    static = params.static_wheel_load_n
    return {
        "ft_std_over_static": float(np.std(response.ft) / static),
        "unloaded_fraction": float(np.mean(response.ft >= static)),
        "min_wheel_load_n": float(static - np.max(response.ft)),
    }


def _psd_peak_hz(psd: tuple[FloatArray, FloatArray]) -> float:
    f, p = psd
    return float(f[1:][np.argmax(p[1:])]) if f.size > 1 else 0.0


def metrics(
    sc: Scenarios,
    centres: tuple[float, ...] = DEFAULT_CENTRES_S,
    half_width: float = DEFAULT_HALF_WIDTH_S,
) -> dict[str, Any]:
    """The comparison of both scenarios as a plain JSON-able dict (see module docstring)."""
    t, w, r = sc.t, sc.without, sc.with_ripple
    dt = uniform_step(t)
    signals = {}
    for name in SIGNALS:
        y0, y1 = w.signal(name), r.signal(name)
        rms0, rms1 = rms(y0), rms(y1)
        signals[name] = {
            "unit": UNITS[name],
            "rms_without": rms0,
            "rms_with": rms1,
            "rms_growth_pct": growth_pct(rms0, rms1),
            "peak_growth_pct": peak_growth_pct(t, y0, y1, centres, half_width),
        }
    static = sc.params.static_wheel_load_n
    comfort0, comfort1 = weighted_rms(w.z2dd, dt), weighted_rms(r.z2dd, dt)
    psd0, psd1 = acceleration_psd(w), acceleration_psd(r)
    cls = road_class(sc.road.road_class)
    return {
        "duration_s": float(t[-1] - t[0]),
        "dt_s": dt,
        "samples": int(t.size),
        "resampled": sc.resampled,
        "road": {
            "class": cls.name,
            "speed_m_s": sc.road.speed_m_s,
            "seed": sc.road.seed,
            "method": sc.road.method,
            "gd_n0_m3": cls.gd_n0_m3,
            "n_min_cycles_m": sc.road.n_min,
            "n_max_cycles_m": sc.road.n_max,
            "rms_m": rms(sc.zr),
        },
        "torque": {
            "mean_nm": float(np.mean(sc.torque_nm)),
            "min_nm": float(np.min(sc.torque_nm)),
            "max_nm": float(np.max(sc.torque_nm)),
            "ripple_only": sc.ripple_only,
            "fe_rms_n": rms(sc.fe),
        },
        "window": {"centres_s": list(centres), "half_width_s": half_width},
        "signals": signals,
        "road_holding": {
            "static_load_n": static,
            "without": road_holding(w, sc.params),
            "with": road_holding(r, sc.params),
        },
        "comfort": {
            "weighting": "ISO 2631-1 Wk, body acceleration z2dd",
            "weighted_rms_without_m_s2": comfort0,
            "weighted_rms_with_m_s2": comfort1,
            "growth_pct": growth_pct(comfort0, comfort1),
        },
        "psd": {
            name: {
                "peak_hz_without": _psd_peak_hz(psd0[name]),
                "peak_hz_with": _psd_peak_hz(psd1[name]),
            }
            for name in ("z1dd", "z2dd")
        },
        "vehicle": {**asdict(sc.params), "modes": [m.as_dict() for m in modes(sc.params)]},
    }


def compare(
    t: ArrayLike,
    torque_nm: ArrayLike,
    params: QuarterCarParams,
    *,
    road: str = "B",
    speed: float = 30.0,
    seed: int = 0,
    ripple_only: bool = False,
    centres: tuple[float, ...] = DEFAULT_CENTRES_S,
    half_width: float = DEFAULT_HALF_WIDTH_S,
    **road_options: Any,
) -> dict[str, Any]:
    """Both scenarios for a torque trace, and their metrics as a JSON-able dict.

    ``road_options`` go to :class:`RoadSpec` (``method``, ``n_min``, ``n_max``,
    ``stationary_start``)."""
    spec = RoadSpec(road_class=road, speed_m_s=speed, seed=seed, **road_options)
    return metrics(run_scenarios(params, t, torque_nm, spec, ripple_only), centres, half_width)
