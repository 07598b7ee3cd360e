"""Emulated instruments serving the bench's wire protocols (``wire``) from the simulated world.

- :class:`Rs485LineEmulator`: one RS485 line (the instruments of ``LINE_EMULATORS`` at their
  unit ids: :func:`line_instruments`) on a pty pair, with optional wire timing and fault
  injection.
- :class:`DriveEmulator`: the motor drive on a python-can bus (``service`` before
  ``world.advance``, ``publish`` after).
- :class:`EmulatedBench`: the world, the line, the drive and the faults stepped as one (the
  simulated bench's only stepping sequence, which keeps the ground truth).
- :class:`RealTimeWorld`: steps an :class:`EmulatedBench` to wall time (real-time runs,
  ``bench sim serve``).
- :class:`WorldView`: the little of the world the emulators see.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from sim.emulators.instruments import (
    LINE_EMULATORS,
    BrakeMonitorEmulator,
    DeviceRefusal,
    EmulatedInstrument,
    LoadControllerEmulator,
    SensorEmulator,
)
from sim.emulators.motor_drive import DriveEmulator
from sim.emulators.rs485_line import Rs485LineEmulator
from sim.emulators.world_view import WorldView
from wire.profiles import Profile

if TYPE_CHECKING:
    from sim.emulators.bench_world import EmulatedBench
    from sim.emulators.realtime import RealTimeWorld
    from sim.world import WorldParameters

# Loaded when first asked for: they bring the world's compiled kernel, which the emulators'
# classes (and sim.faults, built on them when a config loads) do not need.
_LAZY = {"EmulatedBench": "sim.emulators.bench_world", "RealTimeWorld": "sim.emulators.realtime"}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'sim.emulators' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(module), name)


def line_instruments(
    params: WorldParameters,
    units: Mapping[str, int] | None = None,
    profiles: Mapping[str, Profile | None] | None = None,
    **each: Any,
) -> dict[int, EmulatedInstrument]:
    """The instruments of the bench's RS485 line for ``params``: every one of
    ``LINE_EMULATORS``, keyed by unit id. ``units`` and ``profiles`` are by device name (the
    emulator's ``name``; default: its ``default_unit``, its role's emulated layout);
    ``<name>_unit=`` and ``<name>_profile=`` give one of them. A device of ``units`` that no
    line emulator is named after is served by the generic emulator
    (:class:`sim.emulators.generic.ProfileEmulator`) from its profile, under that name."""
    units, profiles = dict(units or {}), dict(profiles or {})
    for keyword, value in each.items():
        name, _, what = keyword.rpartition("_")
        if name not in LINE_EMULATORS or what not in ("unit", "profile"):
            raise TypeError(f"line_instruments() got an unexpected keyword argument {keyword!r}")
        (units if what == "unit" else profiles)[name] = value
    built: dict[int, EmulatedInstrument] = {}
    for name, emulator in LINE_EMULATORS.items():
        unit = units.get(name, emulator.default_unit)
        assert unit is not None  # a line emulator has a default unit
        built[unit] = emulator.for_world(params, profiles.get(name))
    generic = [name for name in units if name not in LINE_EMULATORS]
    for name in generic:
        profile = profiles.get(name)
        if profile is None:
            raise ValueError(f"{name}: no line emulator of that name, and no profile to "
                             "serve it from")
        from sim.emulators.generic import ProfileEmulator  # the world's state, when needed

        built[units[name]] = ProfileEmulator(profile, name=name)
    if len(built) != len(LINE_EMULATORS) + len(generic):
        raise ValueError(f"the {', '.join([*LINE_EMULATORS, *generic])} need distinct unit "
                         "ids")
    return built


__all__ = [
    "LINE_EMULATORS",
    "BrakeMonitorEmulator",
    "DeviceRefusal",
    "DriveEmulator",
    "EmulatedBench",
    "EmulatedInstrument",
    "LoadControllerEmulator",
    "RealTimeWorld",
    "Rs485LineEmulator",
    "SensorEmulator",
    "WorldView",
    "line_instruments",
]
