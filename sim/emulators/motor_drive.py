"""The motor drive on a python-can bus, serviced by whoever advances the world.

:meth:`DriveEmulator.service` comes before ``world.advance`` (take the received commands and
apply them) and :meth:`DriveEmulator.publish` after it (heartbeat timeout, status frames at
their periods): both in world time, so virtual-clock runs are deterministic. The sequence is
:meth:`sim.emulators.EmulatedBench.step`'s.

Behaviour: DRIVE_COMMAND with Enable runs the speed loop at SpeedCommand; without Enable the
drive coasts. No command within ``heartbeat_timeout_s`` of world time while enabled disables
the drive and latches fault 1 (CommandTimeout). A latched fault keeps the drive disabled until
a command with ClearFault arrives after its cause has gone; the drive then waits for Enable.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, ClassVar

import can

from sim.emulators.fault_schedule import FaultSchedule
from sim.emulators.world_view import WorldView
from wire.drive_frames import (
    COMMAND,
    HEARTBEAT,
    POWER,
    STATUS,
    STATUS2,
    DriveFault,
    DriveFrames,
    DriveState,
)

if TYPE_CHECKING:  # the world only as a type: sim.faults builds on this class, unloaded
    from sim.world import WorldState


class DriveEmulator:
    """The drive's side of the DBC, driving ``world.set_drive``."""

    name = "drive"  # the [[faults]] device it answers to
    # the [[faults]] kinds it has: kind -> (values it takes, values it requires)
    own_faults: ClassVar[dict[str, tuple[tuple[str, ...], tuple[str, ...]]]] = {
        "can_silence": ((), ()),  # it sends nothing
        "power_silence": ((), ()),  # every frame but DRIVE_POWER
        "health_silence": ((), ()),  # no DRIVE_STATUS2
        "drive_fault": (("code",), ()),  # latches the code, disables itself
        "overspeed": (("speed_rad_s",), ("speed_rad_s",)),  # its speed loop runs to this
    }

    def __init__(
        self,
        world: WorldView,
        bus: can.BusABC,
        *,
        frames: DriveFrames | None = None,
        heartbeat_timeout_s: float = 0.2,
        faults: FaultSchedule | None = None,
    ) -> None:
        self.world = world
        self.bus = bus
        self.frames = frames or DriveFrames()
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self.faults = faults or FaultSchedule()
        sent = (STATUS, STATUS2, HEARTBEAT) + ((POWER,) if POWER in self.frames.ids else ())
        self.periods_s = {name: self.frames.period_s(name) for name in sent}
        self._next_due = dict.fromkeys(self.periods_s, 0.0)
        self._limits = {name: _signal_limits(self.frames, name) for name in sent}
        self.enable_requested = False
        self.speed_command_rad_s = 0.0
        self.fault: int = DriveFault.NONE  # a DriveFault code (injected codes may be others)
        self.last_command_s: float | None = None
        self._fault_injected: set[tuple[int, int]] = set()
        self._counters = dict.fromkeys((STATUS2, HEARTBEAT, POWER), 0)
        self._bus_mark: tuple[float, float] | None = None  # (time, charge) at the last DRIVE_POWER
        self.counts = dict.fromkeys(("commands", "sent", "foreign", "bad_frames"), 0)

    @property
    def state(self) -> DriveState:
        if self.fault != DriveFault.NONE:
            return DriveState.FAULT
        return DriveState.ENABLED if self.enable_requested else DriveState.DISABLED

    # -- before advance -------------------------------------------------------------------------

    def service(self) -> None:
        """Take every received command and apply the resulting state to the world."""
        now = self.world.time_s
        command_id = self.frames.ids[COMMAND]
        while True:
            frame = self.bus.recv(timeout=0.0)
            if frame is None:
                break
            if frame.arbitration_id != command_id:  # not a command (our own frames looped
                self.counts["foreign"] += 1  # back among them): as a drive's ID filter does
                continue
            try:
                decoded = self.frames.decode(frame)
            except ValueError:
                self.counts["bad_frames"] += 1
                continue
            if decoded is None or decoded[0] != COMMAND:
                self.counts["foreign"] += 1
                continue
            self._take_command(decoded[1], now)
        self._check_faults(now)
        self._apply(now)

    def _take_command(self, s: dict[str, Any], now: float) -> None:
        self.counts["commands"] += 1
        self.last_command_s = now
        if s["ClearFault"] and self.fault != DriveFault.NONE and not self._cause_present(now):
            self.fault = DriveFault.NONE
            self.enable_requested = False  # a cleared drive waits for a fresh Enable
            return
        self.enable_requested = bool(s["Enable"]) and self.fault == DriveFault.NONE
        self.speed_command_rad_s = float(s["SpeedCommand"])

    def _cause_present(self, now: float) -> bool:
        return self.faults.active(self.name, "drive_fault", now) is not None

    def _check_faults(self, now: float) -> None:
        for index, spec in enumerate(self.faults.faults):
            key = (self.faults.generation, index)  # once per window (each arming opens it anew)
            if spec.device == self.name and spec.kind == "drive_fault" \
                    and self.faults.is_active(spec, now) and key not in self._fault_injected:
                self._fault_injected.add(key)
                self._latch(int(DriveFault.OVERCURRENT) if spec.code is None else spec.code)
        timed_out = (
            self.last_command_s is not None
            and now - self.last_command_s > self.heartbeat_timeout_s
        )
        if timed_out and self.enable_requested:
            self._latch(int(DriveFault.COMMAND_TIMEOUT))

    def _latch(self, code: int) -> None:
        if self.fault == DriveFault.NONE:
            self.fault = code
        self.enable_requested = False

    def _apply(self, now: float) -> None:
        if self.state != DriveState.ENABLED:
            self.world.set_drive(False, 0.0)
            return
        overspeed = self.faults.active(self.name, "overspeed", now)
        target = None if overspeed is None else overspeed.speed_rad_s  # required of an overspeed
        reference = self.speed_command_rad_s if target is None else target
        self.world.set_drive(True, float(reference))

    # -- after advance --------------------------------------------------------------------------

    def publish(self) -> None:
        """Heartbeat timeout, then every status frame whose period has come, in world time."""
        now = self.world.time_s
        self._check_faults(now)
        self._apply(now)
        silent = self.faults.active(self.name, "can_silence", now) is not None
        power_silent = self.faults.active(self.name, "power_silence", now) is not None
        health_silent = self.faults.active(self.name, "health_silence", now) is not None
        snapshot = None
        for name, period in self.periods_s.items():
            if now + 1e-12 < self._next_due[name]:
                continue
            self._next_due[name] = (math.floor(now / period + 1e-9) + 1) * period
            if silent or (power_silent and name == POWER):
                self._bus_mark = None  # the next frame after a silence: the value of its step
                continue
            if health_silent and name == STATUS2:
                continue
            snapshot = snapshot or self.world.snapshot()
            self._send(name, snapshot)

    def _send(self, name: str, s: WorldState) -> None:
        if name == POWER:
            signals = {"DcBusVoltage": s.dc_bus_v, "DcBusCurrent": self._mean_bus_current(s),
                       "Counter": self._count(POWER)}
        elif name == STATUS:
            signals = {
                "Speed": s.omega_rad_s,
                "TorqueEstimate": s.te_nm,
                "CurrentD": s.i_d_a,
                "CurrentQ": s.i_q_a,
            }
        else:
            signals = {"State": int(self.state), "Counter": self._count(name)}
            if name == STATUS2:
                signals |= {
                    "DcBusVoltage": s.dc_bus_v,
                    "MotorTemperature": s.motor_temperature_c,
                    "FaultCode": int(self.fault),
                }
        limits = self._limits[name]
        signals = {k: min(max(float(v), limits[k][0]), limits[k][1]) for k, v in signals.items()}
        self.bus.send(self.frames.encode(name, signals), timeout=0.01)
        self.counts["sent"] += 1

    def _count(self, name: str) -> int:
        counter = self._counters[name]
        self._counters[name] = (counter + 1) % 256
        return counter

    def _mean_bus_current(self, s: WorldState) -> float:
        """The DC current averaged since the last DRIVE_POWER (the charge drawn over the time,
        as an integrating current measurement gives it); the last step's at the first frame."""
        mark, self._bus_mark = self._bus_mark, (s.time_s, s.dc_charge_c)
        if mark is None or s.time_s <= mark[0]:
            return s.dc_bus_current_a
        return (s.dc_charge_c - mark[1]) / (s.time_s - mark[0])


def _signal_limits(frames: DriveFrames, message: str) -> dict[str, tuple[float, float]]:
    """Each signal of ``message`` -> the (minimum, maximum) the DBC gives it (infinite where it
    gives none): a value sent is clamped to them."""
    limits = {}
    for sig in frames.db.get_message_by_name(message).signals:
        limits[sig.name] = (-math.inf if sig.minimum is None else float(sig.minimum),
                            math.inf if sig.maximum is None else float(sig.maximum))
    return limits
