"""ISO 8608 road: class table, PSD against Gd(n), the white-noise convention, band limit, seeds."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.signal import welch

from sim.road import generated_psd, iso8608
from sim.road_classes import ROAD_CLASSES, road_class

# ISO 8608 Table 1 (degree of roughness Gd(n0) at n0 = 0.1 cycles/m, in 1e-6 m^3):
# class -> (lower limit, geometric mean, upper limit); A has no lower, H no upper limit.
ISO_TABLE = {
    "A": (0, 16, 32),
    "B": (32, 64, 128),
    "C": (128, 256, 512),
    "D": (512, 1024, 2048),
    "E": (2048, 4096, 8192),
    "F": (8192, 16384, 32768),
    "G": (32768, 65536, 131072),
    "H": (131072, 262144, math.inf),
}


def test_class_table_is_iso_8608() -> None:
    assert list(ROAD_CLASSES) == list("ABCDEFGH")
    for name, (lower, mean, upper) in ISO_TABLE.items():
        cls = ROAD_CLASSES[name]
        assert cls.gd_n0_m3 == pytest.approx(mean * 1e-6, rel=1e-12)
        assert cls.lower_m3 == pytest.approx(lower * 1e-6, rel=1e-12)
        assert cls.upper_m3 == pytest.approx(upper * 1e-6, rel=1e-12)
        assert cls.psd(0.1) == pytest.approx(mean * 1e-6)
        assert cls.psd(0.2) == pytest.approx(mean * 1e-6 / 4)  # (n / n0)^-2
    assert road_class("b") is ROAD_CLASSES["B"]
    with pytest.raises(ValueError, match="not an ISO 8608 class"):
        road_class("J")


def _band_ratios(zr: np.ndarray, dx: float, cls: str) -> tuple[list[float], float]:
    """Welch PSD of a profile over ISO's Gd(n), averaged in octave bands over 0.05-2 cycles/m,
    and the log-log slope fitted over 0.1-2 cycles/m."""
    n, g = welch(zr, fs=1.0 / dx, nperseg=round(400.0 / dx))
    iso = road_class(cls).psd(np.where(n > 0, n, np.inf))
    edges = [0.05, 0.1, 0.2, 0.4, 0.8, 1.6, 2.0]
    ratios = []
    for lo, hi in itertools.pairwise(edges):
        band = (n >= lo) & (n < hi)
        ratios.append(float(g[band].mean() / iso[band].mean()))
    fit = (n >= 0.1) & (n <= 2.0)
    slope = float(np.polyfit(np.log(n[fit]), np.log(g[fit]), 1)[0])
    return ratios, slope


@pytest.mark.parametrize("cls", ["A", "B", "D"])
@pytest.mark.parametrize(("speed", "dt"), [(10.0, 5e-3), (30.0, 1.25e-3)])
def test_filtered_road_psd_matches_iso_within_10_percent(cls: str, speed: float, dt: float) -> None:
    """100 km of road; w(t) with one-sided PSD 1 (held samples would have variance 1/(2 dt))."""
    seed = "ABD".index(cls) + (3 if speed > 20 else 0)
    _t, zr = iso8608(cls, speed, 100_000.0 / speed, dt, seed=seed, stationary_start=True)
    ratios, slope = _band_ratios(zr, speed * dt, cls)
    assert max(abs(r - 1.0) for r in ratios) < 0.10, ratios
    assert slope == pytest.approx(-2.0, abs=0.05)


def test_harmonic_road_psd_matches_iso_within_10_percent() -> None:
    speed, dt = 30.0, 1.25e-3
    _, zr = iso8608("B", speed, 100_000.0 / speed, dt, seed=5, method="harmonics")
    ratios, slope = _band_ratios(zr, speed * dt, "B")
    assert max(abs(r - 1.0) for r in ratios) < 0.10, ratios
    assert slope == pytest.approx(-2.0, abs=0.05)


def test_white_noise_convention_gives_iso_variance_not_twice() -> None:
    """Bare eq. (6) (no band limit): var = integral of Gd(n0) n0^2 / (n^2 + n_min^2) over n > 0
    = Gd(n0) n0^2 pi / (2 n_min). The unit two-sided white noise would give twice this."""
    speed, dt, length = 20.0, 2e-3, 200_000.0
    _, zr = iso8608("C", speed, length / speed, dt, seed=2, n_max=None, stationary_start=True)
    expected = 256e-6 * 0.1**2 * math.pi / (2 * 0.011)
    a = 2 * math.pi * 0.011  # decay rate per metre of the OU process
    rel_sd = math.sqrt(2.0 / (a * length))  # std of a variance estimate over the profile
    assert abs(np.var(zr) / expected - 1.0) < 4 * rel_sd
    assert 4 * rel_sd < 0.5  # the test separates the two conventions


def test_band_limit_makes_road_velocity_independent_of_dt() -> None:
    """With the band limit the RMS of zr' converges as dt shrinks; without it, it grows as
    1/sqrt(dt) (zr' is white), which would make Ft and z1dd depend on the sample rate."""

    def rate_rms(dt: float, n_max: float | None) -> float:
        _, zr = iso8608("B", 30.0, 20.0, dt, seed=4, n_max=n_max, stationary_start=True)
        return float(np.std(np.diff(zr) / dt))

    limited = [rate_rms(dt, 10.0) for dt in (4e-4, 1e-4)]
    bare = [rate_rms(dt, None) for dt in (4e-4, 1e-4)]
    assert limited[1] == pytest.approx(limited[0], rel=0.05)
    assert bare[1] / bare[0] == pytest.approx(2.0, rel=0.05)  # sqrt(4)


def test_generated_psd_is_iso_inside_the_band() -> None:
    n = np.array([0.05, 0.1, 1.0, 2.0])
    ratio = generated_psd("B", n) / road_class("B").psd(n)
    assert np.all(ratio > 0.95) and np.all(ratio <= 1.0)
    assert generated_psd("B", 10.0) == pytest.approx(road_class("B").psd(10.0) / 2, rel=1e-3)


def test_same_seed_same_road_and_longer_run_extends_it() -> None:
    t1, a = iso8608("B", 30.0, 2.0, 1e-3, seed=7)
    _, b = iso8608("B", 30.0, 2.0, 1e-3, seed=7)
    _, c = iso8608("B", 30.0, 2.0, 1e-3, seed=8)
    _, longer = iso8608("B", 30.0, 3.0, 1e-3, seed=7)
    assert t1.size == 2001 and t1[-1] == pytest.approx(2.0)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    np.testing.assert_array_equal(longer[: a.size], a)
    _, h1 = iso8608("B", 30.0, 2.0, 1e-3, seed=7, method="harmonics")
    _, h2 = iso8608("B", 30.0, 2.0, 1e-3, seed=7, method="harmonics")
    np.testing.assert_array_equal(h1, h2)


def test_filtered_road_starts_at_rest_unless_stationary() -> None:
    _, zr = iso8608("B", 30.0, 1.0, 1e-3, seed=0)
    assert zr[0] == 0.0
    starts = [iso8608("B", 30.0, 0.01, 1e-3, seed=s, stationary_start=True)[1][0]
              for s in range(400)]
    stationary_sd = math.sqrt(64e-6 * 0.01 * math.pi / (2 * 0.011))  # band limit: ~0.01% less
    assert np.std(starts) == pytest.approx(stationary_sd, rel=0.15)  # 400 draws: sd 3.5%


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"speed": 0.0}, "speed must be positive"),
        ({"dt": -1.0}, "dt must be positive"),
        ({"duration": 0.0}, "duration"),
        ({"n_max": 0.001}, "must exceed n_min"),
        ({"method": "fractal"}, "method"),
    ],
)
def test_bad_road_arguments_name_the_parameter(kwargs: dict, message: str) -> None:
    args = {"speed": 30.0, "duration": 1.0, "dt": 1e-3} | kwargs
    with pytest.raises(ValueError, match=message):
        iso8608("B", args.pop("speed"), args.pop("duration"), args.pop("dt"), **args)
