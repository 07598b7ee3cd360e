"""The load controller (Magtrol DSP7000 role): drives the powder brake's excitation current.

Modes: free-run (no current), current (open loop), torque (its own closed loop), and, on the
emulator only, ideal torque (the setpoint applied at the shaft, as in the paper's simulation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from drivers.instrument import Instrument
from drivers.modbus_rtu import ModbusRtuClient
from drivers.profile_reader import ProfileReader
from wire.emulated import emulated_profile
from wire.profiles import BadValue, Profile, encode_value
from wire.registers import (
    LOAD_CLEAR_ALARM,
    LOAD_CONTROLLER,
    AlarmCause,
    LoadMode,
    LoadStatus,
    status_heartbeat,
)
from wire.timing import (
    TransactionSize,
    read_registers_size,
    write_register_size,
    write_registers_size,
)

RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)


@dataclass(frozen=True)
class LoadStatusReading:
    """The controller's status block."""

    status: LoadStatus
    alarm_cause: AlarmCause
    brake_current_a: float
    measured_torque_nm: float
    heartbeat: int = 0  # bits 8-15 of the status register: the controller's cycle counter

    @property
    def alarm(self) -> bool:
        return LoadStatus.ALARM in self.status


@dataclass(frozen=True)
class LoadSettings:
    """Everything writable, as read back from the controller."""

    mode: LoadMode
    torque_setpoint_nm: float
    current_setpoint_a: float
    torque_ramp_nm_s: float
    current_ramp_a_s: float
    pid_kp: float
    pid_ki: float
    pid_kd: float
    speed_alarm_rpm: float
    torque_alarm_nm: float
    power_alarm_w: float
    host_timeout_s: float = 0.0  # the communications watchdog; 0 = off (or the profile has none)


STATUS_NAMES = ("status", "alarm_cause", "brake_current", "measured_torque")
SETTINGS_NAMES = ("mode", "torque_setpoint", "current_setpoint", "torque_ramp", "current_ramp",
                  "pid_kp", "pid_ki", "pid_kd", "speed_alarm", "torque_alarm", "power_alarm",
                  "command", "host_timeout")


class LoadController(Instrument):
    """Setpoints, mode, ramps, PID gains, alarm limits and status of the load controller, in the
    layout of its profile (default: the emulated controller's, ``docs/registers.md``).

    Reads take as few block reads as the layout allows; writes of consecutive registers are one
    function-16 transaction, a single register function 06.
    """

    register_map = LOAD_CONTROLLER
    SETPOINT_SIZE: TransactionSize = write_register_size()  # one setpoint register (function 06)
    COMMAND_SIZE: TransactionSize = write_registers_size(3)  # mode + both setpoints (function 16)
    STATUS_SIZE: TransactionSize = read_registers_size(4)
    SETTINGS_SIZE: TransactionSize = read_registers_size(13)

    def __init__(self, client: ModbusRtuClient, unit: int = 2, *, profile: Profile | None = None,
                 name: str = "load_controller") -> None:
        super().__init__(client, unit, name)
        own: Profile = profile or emulated_profile("load_controller")
        if own.role != "load_controller":
            raise ValueError(f"profile {own.name} is a {own.role}")
        self.profile = self.own = own
        self._status = ProfileReader(client, unit, own, STATUS_NAMES)
        self._settings = ProfileReader(client, unit, own,
                                       [n for n in SETTINGS_NAMES if n in own.values])

    def _words(self, name: str, value: float) -> tuple[int, tuple[int, ...]]:
        spec = self.own.values.get(name)
        if spec is None or not spec.writable:
            raise ValueError(f"{name}: not a writable value of profile {self.own.name}")
        try:
            return spec.address, encode_value(spec, value, self.own.device.word_order,
                                              clamp=False)
        except BadValue as exc:
            raise ValueError(f"{name}: {exc}") from None

    def _write(self, *values: tuple[str, float]) -> None:
        """Write values; registers that follow each other go in one transaction."""
        parts = sorted(self._words(name, value) for name, value in values)
        groups: list[tuple[int, list[int]]] = []
        for address, part in parts:
            if groups and groups[-1][0] + len(groups[-1][1]) == address:
                groups[-1][1].extend(part)
            else:
                groups.append((address, list(part)))
        for address, words in groups:
            if len(words) == 1:
                self.client.write_register(self.unit, address, words[0])
            else:
                self.client.write_registers(self.unit, address, tuple(words))

    def command(self, mode: LoadMode, setpoint: float) -> None:
        """Mode and its setpoint in one transaction (Nm for torque modes, A for current)."""
        torque = setpoint if mode in (LoadMode.TORQUE, LoadMode.IDEAL_TORQUE) else 0.0
        current = setpoint if mode == LoadMode.CURRENT else 0.0
        self._write(("mode", int(mode)), ("torque_setpoint", torque),
                    ("current_setpoint", current))

    def set_mode(self, mode: LoadMode) -> None:
        self._write(("mode", int(mode)))

    def set_torque(self, setpoint_nm: float) -> None:
        """Torque setpoint (modes torque and ideal torque), one function-06 transaction."""
        self._write(("torque_setpoint", setpoint_nm))

    def set_current(self, setpoint_a: float) -> None:
        """Brake current setpoint (mode current), one function-06 transaction."""
        self._write(("current_setpoint", setpoint_a))

    def set_ramps(self, torque_nm_s: float = 0.0, current_a_s: float = 0.0) -> None:
        """Ramp rates of the setpoints (0 = step)."""
        self._write(("torque_ramp", torque_nm_s), ("current_ramp", current_a_s))

    def set_pid(self, kp: float, ki: float, kd: float = 0.0) -> None:
        """Gains of the controller's torque loop (mode torque)."""
        self._write(("pid_kp", kp), ("pid_ki", ki), ("pid_kd", kd))

    def set_alarm_limits(
        self, speed_rad_s: float = 0.0, torque_nm: float = 0.0, power_w: float = 0.0
    ) -> None:
        """Limits above which the controller releases the brake and latches an alarm (0 = off)."""
        self._write(("speed_alarm", speed_rad_s * RAD_S_TO_RPM), ("torque_alarm", torque_nm),
                    ("power_alarm", power_w))

    def has_host_timeout(self) -> bool:
        """Whether the profile has a communications watchdog (``host_timeout``)."""
        spec = self.own.values.get("host_timeout")
        return spec is not None and spec.writable

    def set_host_timeout(self, timeout_s: float) -> None:
        """The controller's communications watchdog: free-run and an alarm after ``timeout_s``
        without a write from the host (0 = off); ValueError when its profile has none."""
        self._write(("host_timeout", timeout_s * 1000.0))

    def clear_alarm(self) -> None:
        self._write(("command", LOAD_CLEAR_ALARM))

    def read_status(self) -> LoadStatusReading:
        """Status bits, alarm cause, brake current and torque (one transaction by default)."""
        v = self._status.read_values()
        cause = int(v["alarm_cause"])
        return LoadStatusReading(
            status=LoadStatus(int(v["status"]) & 0x1F),
            alarm_cause=AlarmCause(cause) if cause in AlarmCause._value2member_map_
            else AlarmCause.NONE,
            brake_current_a=v["brake_current"],
            measured_torque_nm=v["measured_torque"],
            heartbeat=status_heartbeat(int(v["status"])),
        )

    def read_settings(self) -> LoadSettings:
        """Read back every writable register (one transaction by default); a value the profile
        lacks reads 0."""
        v = self._settings.read_values()
        return LoadSettings(
            mode=LoadMode(int(v["mode"])),
            torque_setpoint_nm=v["torque_setpoint"],
            current_setpoint_a=v["current_setpoint"],
            torque_ramp_nm_s=v.get("torque_ramp", 0.0),
            current_ramp_a_s=v.get("current_ramp", 0.0),
            pid_kp=v.get("pid_kp", 0.0),
            pid_ki=v.get("pid_ki", 0.0),
            pid_kd=v.get("pid_kd", 0.0),
            speed_alarm_rpm=v.get("speed_alarm", 0.0),
            torque_alarm_nm=v.get("torque_alarm", 0.0),
            power_alarm_w=v.get("power_alarm", 0.0),
            host_timeout_s=v.get("host_timeout", 0.0) / 1000.0,
        )
