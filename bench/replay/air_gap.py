"""The motor's air-gap torque from what a torque sensor measures: ``Te = Ts + J dw/dt``.

A sensor between the motor and the brake measures the shaft torque ``Ts``; the force on the
wheel (``Fe = Te / r``, eq. 5) comes from the electromagnetic (air-gap) torque ``Te``, whose
ripple also accelerates the rotor: with a stiff coupling, ``Te = Ts + J_rotor dw/dt``, so the
shaft carries only ``J_load / (J_rotor + J_load)`` of the ripple (79 % on the paper's bench).
The sensor's first-order bandwidth attenuates it further (80 % at 382 Hz for 500 Hz). Both are
undone here, from the sensor's own torque and speed samples: each trace divided by the
sensor's response ``1 / (1 + j f / f_c)`` in the frequency domain, then ``J dw/dt`` added
(spectral derivative). The record is mirrored before the transform, so its ends do not wrap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]


@dataclass(frozen=True)
class AirGapCorrection:
    """What the correction used (``None``: that part was not applied)."""

    rotor_inertia_kg_m2: float | None
    sensor_bandwidth_hz: float | None

    def describe(self) -> str:
        parts = []
        if self.sensor_bandwidth_hz is not None:
            parts.append(f"the sensor's {self.sensor_bandwidth_hz:g} Hz bandwidth undone")
        if self.rotor_inertia_kg_m2 is not None:
            parts.append(f"+ J dw/dt with the rotor's J = {self.rotor_inertia_kg_m2:g} kg m^2")
        return ", ".join(parts) or "none"


def _spectrum(x: FloatArray) -> ComplexArray:
    return np.fft.rfft(np.concatenate([x, x[::-1]]))


def air_gap_torque(
    step_s: float,
    shaft_torque_nm: FloatArray,
    speed_rad_s: FloatArray,
    correction: AirGapCorrection,
) -> FloatArray:
    """``Te`` on the same uniform grid (``step_s``) as the sensor's samples."""
    n = shaft_torque_nm.size
    f = np.fft.rfftfreq(2 * n, step_s)
    inverse: ComplexArray = np.ones_like(f, dtype=np.complex128)
    if correction.sensor_bandwidth_hz is not None:
        inverse = (1.0 + 1j * f / correction.sensor_bandwidth_hz).astype(np.complex128)
    spectrum = _spectrum(shaft_torque_nm) * inverse
    if correction.rotor_inertia_kg_m2 is not None and np.all(np.isfinite(speed_rad_s)):
        derivative = 2j * np.pi * f * correction.rotor_inertia_kg_m2
        spectrum = spectrum + _spectrum(speed_rad_s) * inverse * derivative
    return np.fft.irfft(spectrum, 2 * n)[:n]
