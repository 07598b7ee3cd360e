"""The ISO 8608 road classes (A to H): ``Gd(n0)``, the class bounds and the PSD ``Gd(n)``.

A module of its own, without SciPy or numba, so that what only names a class (a study's plan,
a command's ``--road`` choices) does not import the road generator (:mod:`sim.road`, 0.6 s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

N0_CYCLES_M = 0.1  # ISO 8608 reference spatial frequency


@dataclass(frozen=True)
class RoadClass:
    """One ISO 8608 class: ``Gd(n0)`` in m^3 (geometric mean) and the class bounds."""

    name: str
    gd_n0_m3: float
    lower_m3: float  # 0 for class A
    upper_m3: float  # inf for class H

    def psd(self, n_cycles_m: FloatArray | float) -> FloatArray:
        """ISO 8608 one-sided displacement PSD Gd(n) in m^3 (m^2 per cycle/m)."""
        n = np.asarray(n_cycles_m, dtype=np.float64)
        return self.gd_n0_m3 * (n / N0_CYCLES_M) ** -2


def _class_table() -> dict[str, RoadClass]:
    table = {}
    for i, name in enumerate("ABCDEFGH"):
        mean = 16e-6 * 4.0**i
        table[name] = RoadClass(
            name,
            gd_n0_m3=mean,
            lower_m3=0.0 if name == "A" else mean / 2.0,
            upper_m3=math.inf if name == "H" else mean * 2.0,
        )
    return table


ROAD_CLASSES: dict[str, RoadClass] = _class_table()


def road_class(name: str | RoadClass) -> RoadClass:
    """The ISO 8608 class ``name`` (``"A"`` to ``"H"``, any case)."""
    if isinstance(name, RoadClass):
        return name
    key = str(name).strip().upper()
    if key not in ROAD_CLASSES:
        raise ValueError(f"road class {name!r} is not an ISO 8608 class (A to H)")
    return ROAD_CLASSES[key]
