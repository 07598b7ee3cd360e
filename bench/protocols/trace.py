"""The measured record of a run that acceptance checks and metrics are computed from."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Trace:
    """One row per tick: bench time, sensor torque and speed, load reference, brake temperature,
    and the further ``columns`` its protocol declares (``BenchProtocol.TRACE_COLUMNS``, filled
    by the loop from each tick's ``Setpoint.columns``).

    Ticks without a fresh sensor sample hold NaN in the measured columns; statistics skip them.
    """

    t_s: FloatArray
    torque_nm: FloatArray
    speed_rad_s: FloatArray
    load_reference_nm: FloatArray
    brake_temperature_c: FloatArray
    columns: Mapping[str, FloatArray] = field(default_factory=dict)

    def column(self, name: str) -> FloatArray:
        """A column its protocol declared (KeyError naming the declared ones if not)."""
        if name not in self.columns:
            raise KeyError(f"the trace has no column {name!r} (its protocol declares: "
                           f"{', '.join(self.columns) or 'none'})")
        return self.columns[name]

    @classmethod
    def from_columns(
        cls,
        t_s: npt.ArrayLike,
        torque_nm: npt.ArrayLike,
        speed_rad_s: npt.ArrayLike,
        load_reference_nm: npt.ArrayLike,
        brake_temperature_c: npt.ArrayLike | None = None,
        columns: Mapping[str, npt.ArrayLike] | None = None,
    ) -> Trace:
        t = np.asarray(t_s, dtype=np.float64).ravel()
        torque, speed, reference = (
            np.asarray(c, dtype=np.float64).ravel()
            for c in (torque_nm, speed_rad_s, load_reference_nm)
        )
        temperature = (
            np.full(t.size, np.nan)
            if brake_temperature_c is None
            else np.asarray(brake_temperature_c, dtype=np.float64).ravel()
        )
        more = {name: np.asarray(c, dtype=np.float64).ravel()
                for name, c in (columns or {}).items()}
        sizes = {t.size, temperature.size, torque.size, speed.size, reference.size,
                 *(c.size for c in more.values())}
        if len(sizes) != 1:
            raise ValueError(f"trace columns differ in length: {sorted(sizes)}")
        return cls(t, torque, speed, reference, temperature, more)

    def window(self, start_s: float, end_s: float = np.inf) -> npt.NDArray[np.bool_]:
        """Rows in ``[start_s, end_s)`` that hold a measurement."""
        measured = np.isfinite(self.torque_nm) & np.isfinite(self.speed_rad_s)
        return (self.t_s >= start_s) & (self.t_s < end_s) & measured

    def measured(self) -> Trace:
        """Only the rows that hold a measurement (for the step-load metrics)."""
        keep = np.isfinite(self.torque_nm) & np.isfinite(self.speed_rad_s)
        return Trace(self.t_s[keep], self.torque_nm[keep], self.speed_rad_s[keep],
                     self.load_reference_nm[keep], self.brake_temperature_c[keep],
                     {name: c[keep] for name, c in self.columns.items()})

