"""Table 2 of the paper, the quarter car with in-wheel motor: the validated ``[vehicle]`` config
table (:class:`VehicleParameters`) and the same values in the model's symbols
(:class:`QuarterCarParams`, what ``sim.quarter_car`` simulates), and the names and units of the
model's outputs (here, not there, so that naming them imports no SciPy or numba)."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

from pydantic import Field

from sim.parameters import Section

GRAVITY_M_S2 = 9.80665

# The quarter car's outputs, in the order of the paper's Figs. 9-16, and their units.
SIGNALS: tuple[str, ...] = ("fn", "ft", "z1dd", "z2dd", "z1d", "z2d", "z1", "z2")
UNITS: dict[str, str] = {
    "fn": "N", "ft": "N", "z1dd": "m/s^2", "z2dd": "m/s^2",
    "z1d": "m/s", "z2d": "m/s", "z1": "m", "z2": "m",
}


class VehicleParameters(Section):
    """``[vehicle]``: masses, tyre and suspension of the quarter car (eq. 1-5)."""

    name: str = ""
    description: str = ""
    unsprung_mass_kg: float = Field(gt=0)  # m1, wheel without the motor
    sprung_mass_kg: float = Field(gt=0)  # m2
    motor_mass_kg: float = Field(ge=0)  # m3, the in-wheel motor
    tyre_stiffness_n_m: float = Field(gt=0)  # k1
    tyre_damping_n_s_m: float = Field(ge=0)  # c1
    suspension_stiffness_n_m: float = Field(gt=0)  # k2
    suspension_damping_n_s_m: float = Field(ge=0)  # c2
    wheel_radius_m: float = Field(gt=0)  # r

    def quarter_car(self) -> QuarterCarParams:
        """The quarter-car model parameters of this table."""
        return QuarterCarParams.from_vehicle(self)


@dataclass(frozen=True)
class QuarterCarParams:
    """Table 2: masses in kg, stiffnesses in N/m, dampings in N s/m, wheel radius in m."""

    m1: float  # unsprung mass without the motor
    m2: float  # sprung mass
    m3: float  # in-wheel motor mass (part of the unsprung mass)
    k1: float  # tyre stiffness
    c1: float  # tyre damping
    k2: float  # suspension stiffness
    c2: float  # suspension damping
    r: float  # wheel radius

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise ValueError(f"quarter car {f.name} must be a finite number, got {value!r}")
        for name in ("m1", "m2", "k1", "k2", "r"):
            if getattr(self, name) <= 0:
                raise ValueError(f"quarter car {name} must be positive, got {getattr(self, name)}")
        for name in ("m3", "c1", "c2"):
            if getattr(self, name) < 0:
                raise ValueError(f"quarter car {name} must not be negative")

    @classmethod
    def from_vehicle(cls, vehicle: VehicleParameters) -> QuarterCarParams:
        """From a validated ``[vehicle]`` table."""
        return cls(
            m1=vehicle.unsprung_mass_kg,
            m2=vehicle.sprung_mass_kg,
            m3=vehicle.motor_mass_kg,
            k1=vehicle.tyre_stiffness_n_m,
            c1=vehicle.tyre_damping_n_s_m,
            k2=vehicle.suspension_stiffness_n_m,
            c2=vehicle.suspension_damping_n_s_m,
            r=vehicle.wheel_radius_m,
        )

    @classmethod
    def from_toml(cls, path: str | Path) -> QuarterCarParams:
        """From the ``[vehicle]`` table of a file like ``configs/vehicle/paper.toml`` (no includes
        or overrides: the CLI loads through ``bench.config`` for those)."""
        with open(path, "rb") as fh:
            table = tomllib.load(fh).get("vehicle")
        if table is None:
            raise ValueError(f"{path}: no [vehicle] table")
        return cls.from_vehicle(VehicleParameters.model_validate(table))

    @property
    def unsprung_mass(self) -> float:
        """``m1 + m3``: the wheel carries the motor (eq. 1)."""
        return self.m1 + self.m3

    @property
    def static_wheel_load_n(self) -> float:
        """Weight on the tyre, ``(m1 + m2 + m3) g``: the wheel unloads when ``Ft`` reaches it."""
        return (self.m1 + self.m2 + self.m3) * GRAVITY_M_S2
