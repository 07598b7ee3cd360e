"""The motor drive's CAN frames: the DBC codec, the message names and the drive's enums.

Frames are defined by the DBC ``configs/can/motor_drive.dbc`` (shipped as ``wire.dbc``; documented
in ``docs/can.md``)
and encoded and decoded with cantools. The DBC describes node 1; node ``n`` adds ``n - 1`` to
every frame id. Used by the host driver (``drivers.motor_drive``) and the drive emulator
(``sim.emulators.motor_drive``) alike.
"""

from __future__ import annotations

import functools
from enum import IntEnum
from importlib.resources import files
from pathlib import Path
from typing import Any

import can
import cantools


def shipped_dbc() -> Path:
    """The DBC shipped as the package ``wire.dbc`` (the repository's ``configs/can/``)."""
    try:
        return Path(str(files("wire.dbc"))) / "motor_drive.dbc"
    except ModuleNotFoundError:  # a checkout whose editable install predates the mapping
        return Path(__file__).resolve().parents[1] / "configs" / "can" / "motor_drive.dbc"


DEFAULT_DBC = shipped_dbc()
COMMAND = "DRIVE_COMMAND"
STATUS = "DRIVE_STATUS"
STATUS2 = "DRIVE_STATUS2"
HEARTBEAT = "DRIVE_HEARTBEAT"
POWER = "DRIVE_POWER"  # optional: a DBC without it has no DC bus current


class DriveState(IntEnum):
    DISABLED = 0
    ENABLED = 1
    FAULT = 2


class DriveFault(IntEnum):
    NONE = 0
    COMMAND_TIMEOUT = 1  # no DRIVE_COMMAND within the heartbeat timeout
    OVERCURRENT = 2
    OVERVOLTAGE = 3
    UNDERVOLTAGE = 4
    OVERTEMPERATURE = 5
    ENCODER_FAULT = 6


def drive_fault_name(code: int) -> str:
    """The DBC's name of a drive fault code (``1`` -> ``CommandTimeout``); -1 is the FAULT state
    with no code, any other unknown code is ``unknown``."""
    if code == -1:
        return "fault state without a code"
    try:
        return "".join(part.capitalize() for part in DriveFault(code).name.split("_"))
    except ValueError:
        return "unknown"


def drive_state(value: float) -> DriveState:
    """The State signal as a :class:`DriveState`; codes it does not define read as FAULT."""
    code = int(value)
    return DriveState(code) if code in DriveState._value2member_map_ else DriveState.FAULT


@functools.lru_cache(maxsize=8)
def _database(path: str, _mtime_ns: int) -> cantools.database.can.Database:
    """The DBC file at ``path``, parsed once per version of it (about 30 ms each time): the
    drive's driver and the simulated drive of one process share it (they only read it)."""
    database = cantools.database.load_file(path)
    if not isinstance(database, cantools.database.can.Database):
        raise ValueError(f"{path}: not a CAN database")
    return database


class DriveFrames:
    """The DBC's messages for one node id: encode to and decode from python-can messages."""

    def __init__(self, dbc_path: str | Path = DEFAULT_DBC, node_id: int = 1) -> None:
        self.db = _database(str(Path(dbc_path).resolve()), Path(dbc_path).stat().st_mtime_ns)
        self.node_id = node_id
        offset = node_id - 1
        self.ids = {m.name: m.frame_id + offset for m in self.db.messages}
        self._by_id = {m.frame_id + offset: m for m in self.db.messages}
        for name in (COMMAND, STATUS, STATUS2, HEARTBEAT):
            if name not in self.ids:
                raise ValueError(f"{dbc_path}: message {name} is missing")

    def period_s(self, name: str) -> float:
        """The cycle time of message ``name`` in seconds (the DBC's ``GenMsgCycleTime``)."""
        cycle_ms = self.db.get_message_by_name(name).cycle_time
        if cycle_ms is None:
            raise ValueError(f"{name}: the DBC gives no cycle time")
        return cycle_ms / 1000.0

    def encode(self, name: str, signals: dict[str, float]) -> can.Message:
        message = self.db.get_message_by_name(name)
        data = message.encode(signals, scaling=True, strict=False)
        return can.Message(arbitration_id=self.ids[name], data=data, is_extended_id=False)

    def decode(self, frame: can.Message) -> tuple[str, dict[str, Any]] | None:
        """(message name, signals) of one of our frames; None for foreign frames.

        Raises ValueError for a frame with our id whose payload does not decode.
        """
        message = self._by_id.get(frame.arbitration_id)
        if message is None or frame.is_extended_id or frame.is_error_frame:
            return None
        try:
            signals = message.decode(bytes(frame.data), decode_choices=False)
        except Exception as exc:  # cantools raises several types for a short/garbled payload
            raise ValueError(f"{message.name}: {exc}") from None
        if not isinstance(signals, dict):  # a container message: not one of the drive's
            raise ValueError(f"{message.name}: not a plain message")
        return message.name, signals
