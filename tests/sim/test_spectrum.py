"""``sim.spectrum.welch`` against ``scipy.signal.welch`` (its defaults), the estimate it stands
in for."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import welch as scipy_welch

from sim.spectrum import welch


@pytest.mark.parametrize(("size", "nperseg"), [(5000, 1000), (5001, 999), (4096, 256),
                                                (300, 1000), (7, 7), (1000, 2), (12345, 2048)])
def test_matches_scipy_welch(size: int, nperseg: int) -> None:
    rng = np.random.default_rng(20261220)  # fixed seed: the same signal every run
    t = np.arange(size) / 500.0
    x = 3.0 + np.sin(2 * np.pi * 12.5 * t) + 0.3 * rng.standard_normal(size)
    f, p = welch(x, fs=500.0, nperseg=nperseg)
    f_ref, p_ref = scipy_welch(x, fs=500.0, nperseg=min(nperseg, size))
    np.testing.assert_allclose(f, f_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(p, p_ref, rtol=1e-10, atol=1e-14 * float(np.max(p_ref)))


def test_a_tone_peaks_at_its_frequency() -> None:
    t = np.arange(20000) / 1000.0
    f, p = welch(np.sin(2 * np.pi * 37.0 * t), fs=1000.0, nperseg=1000)
    assert f[int(np.argmax(p))] == pytest.approx(37.0)


@pytest.mark.parametrize(("bad", "nperseg", "message"), [
    (np.zeros((3, 3)), 4, "1-D signal"), (np.array([]), 4, "at least 2 points"),
    (np.ones(10), 1, "at least 2 points")])
def test_refuses_what_gives_no_estimate(bad: np.ndarray, nperseg: int, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        welch(bad, fs=1.0, nperseg=nperseg)
