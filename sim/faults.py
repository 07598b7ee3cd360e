"""Fault injection: what goes wrong, on which device, in which window of world time.

A config gives faults as an array of tables::

    [[faults]]
    device = "sensor"          # sensor | load_controller | brake_monitor | rs485 | drive
    kind = "late_reply"
    start_s = 2.0
    end_s = 2.5                # default: never ends
    delay_s = 0.08             # kind-specific values (below)

Kinds, their devices and values (defaults in brackets):

- RS485 instruments (sensor, load_controller, brake_monitor), each reply in the window, or only
  the first ``count`` of them: ``no_reply``; ``late_reply`` (``delay_s``); ``corrupt_crc``;
  ``truncated_frame`` (``keep_bytes`` [3]); ``wrong_unit_id`` (``unit_id`` [the unit + 1]);
  ``exception_response`` (``code`` [4, device failure]); ``stuck_value`` (registers frozen at
  their value when the window opened).
- ``rs485``: ``unplug`` (the pty pair closed, its path gone; a new pair behind the same path
  when the window ends).
- ``drive``: ``can_silence`` (the drive sends nothing); ``power_silence`` (the drive sends every
  frame but DRIVE_POWER, its DC bus current); ``health_silence`` (the drive keeps its fast
  status frame and heartbeat but sends no DRIVE_STATUS2); ``drive_fault`` (``code`` [2,
  overcurrent]: the drive latches the code and disables itself; ClearFault after the window
  clears it); ``overspeed`` (``speed_rad_s``: the drive's speed loop runs to this speed whatever
  it is commanded).
- ``brake_monitor``: ``brake_over_temperature`` (``temperature_c`` [150]: the coil temperature
  reads this, status bit over-temperature).
- ``load_controller``: ``estop`` (the e-stop input is active: brake released, alarm latched).

This module is the config's vocabulary of faults, built from the emulators: the devices are
their names (every instrument of the bench line, ``sim.emulators.LINE_EMULATORS``, has the
RS485 kinds) and each declares the kinds it has of its own (``own_faults``). The schedule the
emulators ask is ``sim.emulators.fault_schedule`` (re-exported here).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Literal, get_args

from pydantic import Field, model_validator

from sim.emulators.fault_schedule import REPLY_FAULTS, FaultSchedule, ReplyAction, faulty_reply
from sim.emulators.instruments import LINE_EMULATORS
from sim.emulators.motor_drive import DriveEmulator
from sim.parameters import Section

# The devices are the emulators' names: every instrument of the bench line (LINE_EMULATORS),
# then "sensor_samples" (the sensor's own high-rate port, [rs485.samples] line "own") and
# "instrument" (an extra instrument of [[instruments]], named by `instrument`); the line itself
# ("rs485") and the motor drive.
RS485_DEVICES: tuple[str, ...] = (*LINE_EMULATORS, "sensor_samples", "instrument")
DEVICES: tuple[str, ...] = (*RS485_DEVICES, "rs485", DriveEmulator.name)

if TYPE_CHECKING:
    Device = str
else:
    Device = Literal[DEVICES]  # pydantic checks it (and docs/config.md lists it)
Kind = Literal[
    "no_reply", "late_reply", "corrupt_crc", "truncated_frame", "wrong_unit_id",
    "exception_response", "stuck_value", "unplug", "can_silence", "power_silence",
    "health_silence", "drive_fault", "overspeed",
    "brake_over_temperature", "estop",
]

# kind -> (devices it applies to, values it takes, values it requires): every RS485 device's
# reply faults and stuck registers, the line's unplug, and the kinds each emulator has of its
# own (its ``own_faults``).
KINDS: dict[str, tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]] = {
    "no_reply": (RS485_DEVICES, ("count",), ()),
    "late_reply": (RS485_DEVICES, ("count", "delay_s"), ("delay_s",)),
    "corrupt_crc": (RS485_DEVICES, ("count",), ()),
    "truncated_frame": (RS485_DEVICES, ("count", "keep_bytes"), ()),
    "wrong_unit_id": (RS485_DEVICES, ("count", "unit_id"), ()),
    "exception_response": (RS485_DEVICES, ("count", "code"), ()),
    "stuck_value": (RS485_DEVICES, (), ()),
    "unplug": (("rs485",), (), ()),
}
for _device, _own in ((DriveEmulator.name, DriveEmulator.own_faults),
                      *((e.name, e.own_faults) for e in LINE_EMULATORS.values())):
    for _kind, (_takes, _needs) in _own.items():
        KINDS[_kind] = ((_device,), _takes, _needs)
if set(KINDS) != set(get_args(Kind)):
    raise RuntimeError(f"fault kinds not both declared and given a device: "
                       f"{set(KINDS) ^ set(get_args(Kind))}")
VALUES = ("count", "delay_s", "keep_bytes", "unit_id", "code", "speed_rad_s", "temperature_c")
__all__ = ["DEVICES", "KINDS", "REPLY_FAULTS", "RS485_DEVICES", "VALUES", "FaultSchedule",
           "FaultSpec", "ReplyAction", "faulty_reply"]


class FaultSpec(Section):
    """One ``[[faults]]`` entry: a fault ``kind`` on ``device`` from ``start_s`` to ``end_s``."""

    device: Device
    kind: Kind
    start_s: float = Field(ge=0)
    end_s: float = math.inf
    count: int | None = Field(default=None, ge=1)  # affect only the first `count` replies
    delay_s: float | None = Field(default=None, gt=0)
    keep_bytes: int | None = Field(default=None, ge=0)
    unit_id: int | None = Field(default=None, ge=1, le=247)
    code: int | None = Field(default=None, ge=1, le=255)
    speed_rad_s: float | None = None
    temperature_c: float | None = None
    instrument: str | None = None  # device "instrument": the [[instruments]] name

    @property
    def target(self) -> str:
        """The device name the emulators look this fault up by."""
        return f"instrument:{self.instrument}" if self.device == "instrument" else self.device

    @model_validator(mode="after")
    def _fits_its_kind(self) -> FaultSpec:
        if (self.device == "instrument") != (self.instrument is not None):
            raise ValueError("device \"instrument\" and instrument (its name) go together")
        devices, allowed, required = KINDS[self.kind]
        if self.device not in devices:
            raise ValueError(f"fault {self.kind!r} applies to {' or '.join(devices)}, "
                             f"not {self.device!r}")
        if not self.end_s > self.start_s:
            raise ValueError(f"end_s ({self.end_s}) must be after start_s ({self.start_s})")
        for name in VALUES:
            given = getattr(self, name) is not None
            if given and name not in allowed:
                raise ValueError(f"fault {self.kind!r} takes no {name}")
            if not given and name in required:
                raise ValueError(f"fault {self.kind!r} needs {name}")
        return self

    def active(self, t_s: float) -> bool:
        return self.start_s <= t_s < self.end_s


