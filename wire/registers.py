"""The register maps of the RS485 instruments, shared by the drivers and the emulators.

Documented for users in ``docs/registers.md`` (a test keeps the two in step). Values are scaled
integers: ``engineering value = raw * scale``. 32-bit values occupy two consecutive registers
in the configured word order ("high_first": high word at the lower address, the default; or
"low_first").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum, IntFlag
from functools import cached_property
from typing import Literal

WordOrder = Literal["high_first", "low_first"]
Kind = Literal["uint16", "int16", "uint32", "int32"]

DEVICE_TYPE_ADDRESS = 0x00F0  # every instrument: device type, then firmware version
FIRMWARE_VERSION = 0x0100  # 1.0
# Load controller and brake monitor: bits 8-15 of ``status`` count the device's own cycles
# (mod 256): unchanged between two reads = a frozen device (the sensor has ``sample_count``).
HEARTBEAT_SHIFT = 8
HEARTBEAT_MASK = 0xFF


def status_heartbeat(status_word: int) -> int:
    """The heartbeat counter in bits 8-15 of a status register."""
    return (status_word >> HEARTBEAT_SHIFT) & HEARTBEAT_MASK


@dataclass(frozen=True)
class Register:
    """One value in a map: its address, encoding, scale and access."""

    name: str
    address: int
    kind: Kind
    scale: float = 1.0
    unit: str = ""
    writable: bool = False
    description: str = ""

    @property
    def width(self) -> int:
        """Registers the value occupies (1 or 2)."""
        return 2 if self.kind.endswith("32") else 1

    @property
    def signed(self) -> bool:
        return self.kind.startswith("int")

    @cached_property
    def raw_range(self) -> tuple[int, int]:
        bits = 16 * self.width
        return (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if self.signed else (0, (1 << bits) - 1)

    def to_raw(self, value: float) -> int:
        """Engineering value -> raw integer, rounded and clamped to the register's range."""
        lo, hi = self.raw_range
        if math.isnan(value):
            return 0
        return max(lo, min(hi, round(value / self.scale)))

    def checked_raw(self, value: float) -> int:
        """Engineering value -> raw integer; ValueError if it does not fit (for writes)."""
        lo, hi = self.raw_range
        raw = round(value / self.scale) if math.isfinite(value) else None
        if raw is None or not lo <= raw <= hi:
            low, high = lo * self.scale, hi * self.scale
            raise ValueError(f"{self.name}: {value} {self.unit} outside [{low:g}, {high:g}]")
        return raw

    def from_raw(self, raw: int) -> float:
        return raw * self.scale

    def encode(self, value: float, order: WordOrder = "high_first") -> tuple[int, ...]:
        """Engineering value -> the register words."""
        return encode_raw(self.kind, self.to_raw(value), order)

    def decode(self, words: tuple[int, ...] | list[int], order: WordOrder = "high_first") -> float:
        """The register words -> engineering value."""
        return self.from_raw(decode_raw(self.kind, words, order))


def encode_raw(kind: Kind, raw: int, order: WordOrder = "high_first") -> tuple[int, ...]:
    if kind.endswith("16"):
        return (raw & 0xFFFF,)
    word = raw & 0xFFFFFFFF
    high, low = word >> 16, word & 0xFFFF
    return (high, low) if order == "high_first" else (low, high)


def decode_raw(
    kind: Kind, words: tuple[int, ...] | list[int], order: WordOrder = "high_first"
) -> int:
    if kind.endswith("16"):
        raw = words[0]
        bits = 16
    else:
        high, low = (words[0], words[1]) if order == "high_first" else (words[1], words[0])
        raw = (high << 16) | low
        bits = 32
    if kind.startswith("int") and raw >= 1 << (bits - 1):
        raw -= 1 << bits
    return raw


@dataclass(frozen=True)
class RegisterMap:
    """An instrument's registers behind one read function (03 holding or 04 input)."""

    device: str
    function: int
    device_type: int
    registers: tuple[Register, ...]

    def __getitem__(self, name: str) -> Register:
        return self.by_name[name]

    @cached_property
    def by_name(self) -> dict[str, Register]:
        """Name -> register (worked out once: the emulators and drivers look registers up at
        every request)."""
        return {register.name: register for register in reversed(self.registers)}

    @cached_property
    def by_address(self) -> dict[int, Register]:
        """First address -> register."""
        return {register.address: register for register in reversed(self.registers)}

    def block(self, first: str, last: str) -> tuple[int, int]:
        """(address, count) of the registers from ``first`` to ``last`` inclusive."""
        start = self[first].address
        end = self[last].address + self[last].width
        return start, end - start

    @property
    def span(self) -> tuple[int, int]:
        """(first, last + 1) address of the measurement/config block (ident registers apart)."""
        regular = [r for r in self.registers if r.address < DEVICE_TYPE_ADDRESS]
        return regular[0].address, max(r.address + r.width for r in regular)


def _ident() -> tuple[Register, ...]:
    return (
        Register("device_type", DEVICE_TYPE_ADDRESS, "uint16", description="instrument type code"),
        Register("firmware_version", DEVICE_TYPE_ADDRESS + 1, "uint16",
                 description="0x0100 = 1.0"),
    )


# -- speed & torque sensor (DYN-200 style) -------------------------------------------------------

SENSOR_TARE_COIL = 0x0000  # function 05: ON = zero the torque now, OFF = clear the tare


class SensorStatus(IntFlag):
    OVERRANGE = 1  # |torque| beyond the sensor's range
    TARED = 2  # a tare offset is applied


def sensor_map(
    torque_nm_per_lsb: float = 0.01, speed_rpm_per_lsb: float = 0.1, power_w_per_lsb: float = 0.1
) -> RegisterMap:
    """The sensor's map (function 03). Scales are configuration: vendors differ."""
    return RegisterMap("sensor", 0x03, 0x0201, (
        Register("torque", 0x0000, "int32", torque_nm_per_lsb, "Nm",
                 description="shaft torque, tare applied"),
        Register("speed", 0x0002, "int32", speed_rpm_per_lsb, "rpm", description="shaft speed"),
        Register("power", 0x0004, "int32", power_w_per_lsb, "W",
                 description="torque x speed"),
        Register("sample_count", 0x0006, "uint32", 1.0, "",
                 description="internal samples since power-up (freshness)"),
        Register("status", 0x0008, "uint16", description="bit 0 overrange, bit 1 tared"),
        *_ident(),
    ))


# The sensor's buffer of its recent internal samples (a profile's ``[samples]``, see
# ``wire.profiles.SamplesSpec``): the uint32 index of the newest sample at 0x0100, then the
# newest 60 samples, newest first, torque and speed as int16 each.
SENSOR_SAMPLE_BUFFER: dict[str, object] = {
    "address": 0x0100,
    "function": 3,
    "depth": 60,
    "values": {
        "torque_nm": {"type": "int16", "scale": 0.02, "unit": "Nm"},
        "speed_rad_s": {"type": "int16", "scale": 0.01, "unit": "rad/s"},
    },
}


# -- load controller (DSP7000 role) --------------------------------------------------------------


class LoadMode(IntEnum):
    """What the load controller does with its setpoint (register ``mode``; ``World.set_load``)."""

    FREE_RUN = 0  # brake current 0
    CURRENT = 1  # open loop: the brake current follows the current setpoint
    TORQUE = 2  # closed loop: the controller's own PID on its torque reading
    IDEAL_TORQUE = 3  # emulator only: the setpoint is applied at the shaft (the paper's step)


class LoadStatus(IntFlag):
    ALARM = 1  # an alarm limit tripped: brake released (free-run) until cleared
    RAMP_COMPLETE = 2  # the applied setpoint has reached the commanded one
    BRAKE_ON = 4  # brake current above 10 mA
    WATER_FLOW = 8  # cooling water flowing
    ESTOP = 16  # emergency stop input active


class AlarmCause(IntEnum):
    NONE = 0
    SPEED = 1
    TORQUE = 2
    POWER = 3
    ESTOP = 4
    HOST_TIMEOUT = 5  # no write from the host within host_timeout while the brake was loaded


LOAD_CLEAR_ALARM = 1  # value for register ``command``

LOAD_CONTROLLER = RegisterMap("load_controller", 0x03, 0x0202, (
    Register("mode", 0x0000, "uint16", writable=True,
             description="0 free-run, 1 current, 2 torque (closed loop), 3 ideal torque"),
    Register("torque_setpoint", 0x0001, "int16", 0.01, "Nm", True, "modes 2 and 3"),
    Register("current_setpoint", 0x0002, "uint16", 0.001, "A", True, "mode 1"),
    Register("torque_ramp", 0x0003, "uint16", 1.0, "Nm/s", True,
             "ramp rate of the torque setpoint; 0 = step"),
    Register("current_ramp", 0x0004, "uint16", 0.01, "A/s", True,
             "ramp rate of the current setpoint; 0 = step"),
    Register("pid_kp", 0x0005, "uint16", 0.00001, "A/Nm", True, "torque loop proportional gain"),
    Register("pid_ki", 0x0006, "uint16", 0.0001, "A/(Nm s)", True, "torque loop integral gain"),
    Register("pid_kd", 0x0007, "uint16", 0.00001, "A s/Nm", True, "torque loop derivative gain"),
    Register("speed_alarm", 0x0008, "uint16", 1.0, "rpm", True, "alarm above this; 0 = off"),
    Register("torque_alarm", 0x0009, "uint16", 0.1, "Nm", True, "alarm above this; 0 = off"),
    Register("power_alarm", 0x000A, "uint16", 1.0, "W", True, "alarm above this; 0 = off"),
    Register("command", 0x000B, "uint16", writable=True,
             description="write 1 to clear a latched alarm; reads 0"),
    Register("host_timeout", 0x000C, "uint16", 1.0, "ms", True,
             "communications watchdog: no write from the host for this long while a non-zero "
             "setpoint is applied releases the brake (free-run) and latches alarm 5; 0 = off"),
    Register("status", 0x0010, "uint16",
             description="bit 0 alarm, 1 ramp complete, 2 brake on, 3 water flow, 4 e-stop; "
                         "bits 8-15 heartbeat"),
    Register("alarm_cause", 0x0011, "uint16",
             description="0 none, 1 speed, 2 torque, 3 power, 4 e-stop, 5 host timeout"),
    Register("brake_current", 0x0012, "uint16", 0.001, "A", description="measured coil current"),
    Register("measured_torque", 0x0013, "int16", 0.01, "Nm",
             description="the controller's torque reading"),
    *_ident(),
))

# -- brake monitor ------------------------------------------------------------------------------


class BrakeStatus(IntFlag):
    OVER_TEMPERATURE = 1  # coil above the brake's maximum temperature
    LOW_FLOW = 2  # cooling water below LOW_FLOW_L_MIN


LOW_FLOW_L_MIN = 0.5

BRAKE_MONITOR = RegisterMap("brake_monitor", 0x04, 0x0203, (
    Register("coil_current", 0x0000, "uint16", 0.001, "A", description="excitation current"),
    Register("coil_temperature", 0x0001, "int16", 0.1, "°C"),
    Register("water_inlet_temperature", 0x0002, "int16", 0.1, "°C"),
    Register("water_outlet_temperature", 0x0003, "int16", 0.1, "°C"),
    Register("water_flow", 0x0004, "uint16", 0.01, "l/min"),
    Register("status", 0x0005, "uint16",
             description="bit 0 over-temperature, bit 1 low flow; bits 8-15 heartbeat"),
    *_ident(),
))
