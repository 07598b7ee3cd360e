"""The motor drive's host side on CAN: enable + speed command out, status frames and heartbeat in.

The frames, their codec and the drive's enums are the wire layer's (:mod:`wire.drive_frames`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import can

from drivers.errors import BusError, DriveNotResponding
from wire.drive_frames import (
    COMMAND,
    DEFAULT_DBC,
    HEARTBEAT,
    POWER,
    STATUS,
    STATUS2,
    DriveFrames,
    DriveState,
    drive_state,
)


@dataclass(frozen=True)
class DriveStatus:
    """DRIVE_STATUS: the fast status frame."""

    speed_rad_s: float
    torque_nm: float
    i_d_a: float
    i_q_a: float
    received_s: float  # the driver's clock when it was polled in


@dataclass(frozen=True)
class DriveHealth:
    """DRIVE_STATUS2: the slow status frame."""

    dc_bus_v: float
    motor_temperature_c: float
    fault: int  # a DriveFault value (other codes are passed through)
    state: DriveState
    counter: int
    received_s: float


@dataclass(frozen=True)
class DrivePower:
    """DRIVE_POWER: the DC bus at the inverter input, each the mean over the frame's period."""

    dc_bus_v: float
    dc_bus_current_a: float
    counter: int
    received_s: float

    @property
    def power_w(self) -> float:
        return self.dc_bus_v * self.dc_bus_current_a


@dataclass(frozen=True)
class DriveStats:
    commands_sent: int = 0
    status_frames: int = 0
    health_frames: int = 0
    heartbeats: int = 0
    power_frames: int = 0
    decode_errors: int = 0
    foreign_frames: int = 0


class MotorDrive:
    """The drive's host side. Call :meth:`command` every tick and :meth:`poll` to take frames in.

    ``clock`` stamps received frames: wall time by default; a virtual-clock bench passes its own.
    """

    def __init__(
        self,
        bus: can.BusABC,
        *,
        dbc_path: str | Path = DEFAULT_DBC,
        node_id: int = 1,
        status_timeout_s: float = 0.1,
        clock: Callable[[], float] = time.monotonic,
        name: str = "motor_drive",
    ) -> None:
        self.bus = bus
        self.frames = DriveFrames(dbc_path, node_id)
        self.status_timeout_s = status_timeout_s
        self.clock = clock
        self.name = f"{name} (node {node_id}) on {bus.channel_info}"
        self.status: DriveStatus | None = None
        self.health: DriveHealth | None = None
        self.heartbeat_state: DriveState | None = None
        self.power: DrivePower | None = None
        self._power_frames: list[DrivePower] = []
        self.heartbeat_received_s: float | None = None  # the driver's clock at the last one
        self._counter = 0
        self._counts = dict.fromkeys(DriveStats.__dataclass_fields__, 0)

    @property
    def stats(self) -> DriveStats:
        return DriveStats(**self._counts)

    def command(self, enable: bool, speed_rad_s: float, clear_fault: bool = False) -> None:
        """Send one DRIVE_COMMAND (it is also the host's heartbeat to the drive)."""
        frame = self.frames.encode(
            COMMAND,
            {
                "Enable": int(enable),
                "ClearFault": int(clear_fault),
                "Counter": self._counter,
                "SpeedCommand": max(-327.68, min(327.67, speed_rad_s)),
            },
        )
        try:
            self.bus.send(frame, timeout=0.01)
        except can.CanError as exc:
            raise BusError(self.name, f"cannot send {COMMAND}: {exc}") from None
        self._counter = (self._counter + 1) % 16
        self._counts["commands_sent"] += 1

    def poll(self, timeout_s: float = 0.0) -> int:
        """Take every frame waiting on the bus (the first may be waited for ``timeout_s``)."""
        taken = 0
        wait = timeout_s
        while True:
            try:
                frame = self.bus.recv(timeout=wait)
            except can.CanError as exc:
                raise BusError(self.name, f"receive failed: {exc}") from None
            if frame is None:
                return taken
            wait = 0.0
            taken += 1
            self._take(frame)

    def _take(self, frame: can.Message) -> None:
        try:
            decoded = self.frames.decode(frame)
        except ValueError:
            self._counts["decode_errors"] += 1
            return
        if decoded is None:
            self._counts["foreign_frames"] += 1
            return
        name, s = decoded
        now = self.clock()
        if name == STATUS:
            self.status = DriveStatus(
                s["Speed"], s["TorqueEstimate"], s["CurrentD"], s["CurrentQ"], now
            )
            self._counts["status_frames"] += 1
        elif name == STATUS2:
            self.health = DriveHealth(
                s["DcBusVoltage"], s["MotorTemperature"], int(s["FaultCode"]),
                drive_state(s["State"]), int(s["Counter"]), now,
            )
            self._counts["health_frames"] += 1
        elif name == POWER:
            self.power = DrivePower(s["DcBusVoltage"], s["DcBusCurrent"], int(s["Counter"]), now)
            if len(self._power_frames) < 1000:  # kept until taken (take_power); bounded
                self._power_frames.append(self.power)
            self._counts["power_frames"] += 1
        elif name == HEARTBEAT:
            self.heartbeat_state = drive_state(s["State"])
            self.heartbeat_received_s = now
            self._counts["heartbeats"] += 1

    def take_power(self) -> list[DrivePower]:
        """The DRIVE_POWER frames received since the last call, oldest first (at most 1000)."""
        frames, self._power_frames = self._power_frames, []
        return frames

    def status_age_s(self) -> float:
        """Time since the last DRIVE_STATUS (inf before the first)."""
        if self.status is None:
            return float("inf")
        return self.clock() - self.status.received_s

    def fresh_status(self) -> DriveStatus:
        """The latest DRIVE_STATUS; :class:`DriveNotResponding` if older than the timeout."""
        age = self.status_age_s()
        if self.status is None or age > self.status_timeout_s:
            since = "ever" if self.status is None else f"{age * 1000:.0f} ms"
            raise DriveNotResponding(self.name, f"no {STATUS} frame for {since}")
        return self.status

