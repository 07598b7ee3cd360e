"""Welch's power spectral density, in numpy: the estimate ``scipy.signal.welch`` gives with its
defaults (periodic Hann segments overlapping by half, each segment's mean removed, one-sided,
density scaling, the mean of the periodograms).

Why not ``scipy.signal.welch`` itself: importing ``scipy.signal`` costs about 1.2 s on the
reference machine (SciPy 1.17 parses the docstrings of ``scipy.signal`` and ``scipy.stats`` at
import), and every process that computes a vibration metric paid it: each ``bench vibration``,
``bench replay``, ``bench paper`` and the study workers' fork server, on the study's start-up
path. ``tests/sim/test_spectrum.py`` checks this against ``scipy.signal.welch``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def periodic_hann(n: int) -> FloatArray:
    """The periodic Hann window of ``n`` points (``scipy.signal.get_window("hann", n)``)."""
    return 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n) / n)


def welch(x: ArrayLike, fs: float, nperseg: int) -> tuple[FloatArray, FloatArray]:
    """``(frequency_hz, psd)``: the one-sided PSD of ``x`` (units²/Hz) by Welch's method with
    ``nperseg``-point segments (the whole record when it is shorter)."""
    signal = np.asarray(x, dtype=float)
    if signal.ndim != 1:
        raise ValueError(f"welch needs a 1-D signal, got shape {signal.shape}")
    n = min(int(nperseg), signal.size)
    if n < 2:  # a 1-point periodic Hann window is 0: no estimate
        raise ValueError(f"welch needs segments of at least 2 points, got {n}")
    step = n - n // 2
    count = (signal.size - n) // step + 1
    segments = np.lib.stride_tricks.sliding_window_view(signal, n)[::step][:count]
    window = periodic_hann(n)
    spectra = np.fft.rfft((segments - segments.mean(axis=1, keepdims=True)) * window, axis=1)
    power = (spectra.real**2 + spectra.imag**2).mean(axis=0)
    psd = np.asarray(power / (fs * float(window @ window)), dtype=np.float64)
    psd[1:n - n // 2 if n % 2 == 0 else None] *= 2.0  # one-sided: all but DC (and Nyquist)
    return np.asarray(np.fft.rfftfreq(n, 1.0 / fs), dtype=np.float64), psd
