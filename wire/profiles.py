"""Device profiles: what an RS485 instrument has on the wire, as a TOML file.

A profile names the values of one instrument role (``torque_sensor``, ``load_controller``,
``brake_monitor``, ``power_meter``, ``temperature``, ``drive_status``, ``generic``) with their
address, read function (01 coils, 02 discrete inputs, 03 holding, 04 input registers), type,
word and byte order, scale and offset (``engineering value = raw * scale + offset``; the scale
may come from another register: a decimal point or a resolution), named bits, named values
(``enum``) and sentinels with a meaning (``invalid``). Validated strictly: an unknown key, a bad
type, overlapping registers, a writable input register, a bit beyond its word, an enum clash, a
scale register that is not in the profile, a value the role requires but the profile lacks, or
a raw range the type cannot hold is a :class:`ProfileError` naming the file and the key.
``docs/devices.md`` describes the format; ``configs/devices/`` holds the shipped profiles.

Reading: :meth:`Profile.read_blocks` groups the values into as few block reads as the layout
allows (adjacent registers of one function in one request) and :func:`compile_block` turns a
block into a decoder of its reply words, which refuses what a device must not say (a NaN or
infinite float32, a raw count outside the profile's ``raw_min``/``raw_max``).
"""

from __future__ import annotations

import difflib
import functools
import math
import struct
import sys
import tomllib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

Role = Literal["torque_sensor", "load_controller", "brake_monitor", "power_meter",
               "temperature", "drive_status", "generic"]
ValueType = Literal["bool", "int16", "uint16", "int32", "uint32", "int64", "uint64", "float32",
                    "float64"]
WordOrder = Literal["high_first", "low_first"]
ByteOrder = Literal["big", "little"]
IdentityType = Literal["registers", "uint16", "uint32", "string", "device_id"]
MAX_READ_COUNT = 125  # registers in one function 03/04 request
MAX_BIT_COUNT = 2000  # coils or discrete inputs in one function 01/02 request
BIT_FUNCTIONS = (1, 2)  # coils, discrete inputs: one bit per address
READ_ONLY_FUNCTIONS = (2, 4)  # discrete inputs, input registers: a master cannot write them

# What each role must have, and what it may have (a name outside both is refused: a typo).
REQUIRED: dict[str, tuple[str, ...]] = {
    "torque_sensor": ("torque_nm",),
    "load_controller": ("mode", "torque_setpoint", "current_setpoint", "status", "alarm_cause",
                        "brake_current", "measured_torque"),
    "brake_monitor": ("coil_current", "coil_temperature", "water_inlet_temperature",
                      "water_outlet_temperature", "water_flow", "status"),
    "power_meter": ("voltage_v", "current_a"),
    "temperature": (),  # at least one value in degrees Celsius (a name ending in _c)
    "drive_status": ("status_word",),
    "generic": (),
}
ONE_OF: dict[str, tuple[str, ...]] = {"torque_sensor": ("speed_rpm", "speed_rad_s"),
                                      "power_meter": ("active_power_w", "power_w")}
OPTIONAL: dict[str, tuple[str, ...]] = {
    "torque_sensor": ("power_w", "sample_counter", "status"),
    "load_controller": ("torque_ramp", "current_ramp", "pid_kp", "pid_ki", "pid_kd",
                        "speed_alarm", "torque_alarm", "power_alarm", "command",
                        "host_timeout", "sample_counter", "heartbeat"),
    "brake_monitor": ("sample_counter", "heartbeat"),
    "power_meter": ("power_factor", "frequency_hz", "import_energy_kwh", "export_energy_kwh"),
    "temperature": (),
    "drive_status": ("actual_speed_pct", "control_word", "setpoint_pct"),
    "generic": (),
}
TYPO_CUTOFF = 0.8  # a value name this close to a role's missing name is taken for a typo of it


class ProfileError(ValueError):
    """A profile file is unreadable or invalid: ``source: key: message``."""

    def __init__(self, source: str, key: str | None, message: str) -> None:
        self.source, self.key, self.message = source, key, message
        super().__init__(f"{source}: {key}: {message}" if key else f"{source}: {message}")


class _Strict(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)


def type_width(kind: str) -> int:
    """Registers (or, for ``bool``, bits) a value of ``kind`` occupies: 1, 2 or 4."""
    if kind in ("bool", "int16", "uint16"):
        return 1
    return 4 if kind.endswith("64") else 2


def type_range(kind: str) -> tuple[float, float]:
    """The raw values ``kind`` can hold (floats: their finite range)."""
    if kind == "bool":
        return (0, 1)
    if kind == "float32":
        return (-3.4028234663852886e38, 3.4028234663852886e38)
    if kind == "float64":
        return (-sys.float_info.max, sys.float_info.max)
    bits = 16 * type_width(kind)
    if kind.startswith("int"):
        return (-(1 << (bits - 1)), (1 << (bits - 1)) - 1)
    return (0, (1 << bits) - 1)


class Accuracy(_Strict):
    """A value's stated accuracy, as a datasheet gives it: a limit of error of
    ``percent_of_reading`` % of the reading, plus ``percent_of_range`` % of ``range`` (full
    scale, in the value's unit), plus ``absolute`` (in the value's unit), plus ``digits``
    counts of the value's resolution (its scale)."""

    percent_of_reading: float = Field(default=0.0, ge=0, le=100)
    percent_of_range: float = Field(default=0.0, ge=0, le=100)
    range: float | None = Field(default=None, gt=0)
    absolute: float = Field(default=0.0, ge=0)
    digits: int = Field(default=0, ge=0)

    @model_validator(mode="after")
    def _stated(self) -> Accuracy:
        if not (self.percent_of_reading or self.percent_of_range or self.absolute
                or self.digits):
            raise ValueError("give one of percent_of_reading, percent_of_range (with range), "
                             "absolute or digits")
        if (self.range is None) != (self.percent_of_range == 0):
            raise ValueError("percent_of_range and range go together")
        return self

    def limit(self, reading: float, resolution: float = 0.0) -> float:
        """The limit of error (in the value's unit) of ``reading``; ``resolution``: one count."""
        full = self.range if self.range is not None else 0.0
        return (abs(reading) * self.percent_of_reading / 100.0
                + full * self.percent_of_range / 100.0 + self.absolute
                + self.digits * abs(resolution))


class ValueSpec(_Strict):
    """``[values.NAME]``: one value of the instrument."""

    address: int = Field(ge=0, le=0xFFFF)
    type: ValueType
    function: Literal[1, 2, 3, 4] = 3
    scale: float = 1.0
    offset: float = 0.0
    unit: str = ""
    writable: bool = False
    description: str = ""
    raw_min: float | None = None  # the raw counts the device produces; outside = a bad reply
    raw_max: float | None = None
    word_order: WordOrder | None = None  # of a 32/64-bit value; None: the device's
    byte_order: ByteOrder = "big"  # within each register ("little": the two bytes swapped)
    bits: dict[str, int] | None = None  # named bits of an integer word: name -> bit (0 = LSB)
    enum: dict[str, str] | None = None  # named raw values: "raw" -> name
    invalid: dict[str, str] | None = None  # sentinel raw values: "raw" -> what it means
    scale_register: str | None = None  # another value whose raw value sets this one's scale
    scale_map: dict[str, float] | None = None  # its raw value -> scale (none: 10^-raw)
    accuracy: Accuracy | None = None  # the datasheet's stated accuracy (not on the wire)

    @model_validator(mode="after")
    def _consistent(self) -> ValueSpec:
        if self.scale == 0:
            raise ValueError("scale must not be 0")
        is_bit = self.function in BIT_FUNCTIONS
        if is_bit != (self.type == "bool"):
            raise ValueError("a coil or discrete input (function 1 or 2) is of type bool, and "
                             f"a bool is read by function 1 or 2 (got {self.type}, function "
                             f"{self.function})")
        if self.writable and self.function in READ_ONLY_FUNCTIONS:
            kind = "an input register" if self.function == 4 else "a discrete input"
            raise ValueError(f"writable, but {kind} (function {self.function}) is read-only")
        if self.address + self.width - 1 > 0xFFFF:
            raise ValueError(f"a {self.type} at {self.address:#06x} runs past register 0xFFFF")
        self._check_named()
        lo, hi = type_range(self.type)
        for key, raw in (("raw_min", self.raw_min), ("raw_max", self.raw_max)):
            if raw is not None and not lo <= raw <= hi:
                raise ValueError(f"{key} = {raw:g} is outside the {self.type} range "
                                 f"[{lo:g}, {hi:g}]")
        if self.raw_min is not None and self.raw_max is not None and self.raw_min >= self.raw_max:
            raise ValueError("raw_min must be below raw_max")
        return self

    def _check_named(self) -> None:
        integer = not self.type.startswith("float")
        if (self.bits or self.enum) and not (integer and self.scale == 1 and self.offset == 0):
            raise ValueError("bits and enum name raw integers: an integer type, scale 1, "
                             "offset 0")
        word_bits = 16 * self.width if self.type != "bool" else 1
        for bit_name, bit in (self.bits or {}).items():
            if not 0 <= bit < word_bits:
                raise ValueError(f"bits.{bit_name} = {bit} is beyond the {word_bits}-bit "
                                 f"{self.type}")
        if self.bits and len(set(self.bits.values())) != len(self.bits):
            raise ValueError("bits: two names for one bit")
        enum = self.enum_values()
        if enum is not None and len(set(enum.values())) != len(enum):
            raise ValueError("enum: one name for two values")
        invalid = self.invalid_values()
        if enum and invalid and set(enum) & set(invalid):
            raise ValueError(f"enum and invalid both name raw {min(set(enum) & set(invalid)):g}")
        if self.scale_map is not None and self.scale_register is None:
            raise ValueError("scale_map without scale_register")
        for raw, factor in (self.scale_map or {}).items():
            _raw_key(raw, "scale_map")
            if factor == 0:
                raise ValueError(f"scale_map.{raw}: a scale must not be 0")

    def enum_values(self) -> dict[float, str] | None:
        """``enum`` by raw value (keys parsed; two keys of one value are an error)."""
        return _by_raw(self.enum, "enum")

    def invalid_values(self) -> dict[float, str] | None:
        """``invalid`` sentinels by raw value."""
        return _by_raw(self.invalid, "invalid")

    @property
    def width(self) -> int:
        return type_width(self.type)

    @property
    def raw_limits(self) -> tuple[float, float]:
        lo, hi = type_range(self.type)
        return (lo if self.raw_min is None else self.raw_min,
                hi if self.raw_max is None else self.raw_max)


def _raw_key(text: str, key: str) -> float:
    try:
        return float(int(text, 0))
    except ValueError:
        try:
            return float(text)
        except ValueError:
            raise ValueError(f"{key}.{text}: a key is a raw value (e.g. \"30000\", "
                             f"\"-1\", \"0x8000\")") from None


def _by_raw(table: Mapping[str, str] | None, key: str) -> dict[float, str] | None:
    if table is None:
        return None
    out: dict[float, str] = {}
    for text, name in table.items():
        raw = _raw_key(text, key)
        if raw in out:
            raise ValueError(f"{key}: {text!r} is raw {raw:g} again")
        out[raw] = name
    return out


class IdentitySpec(_Strict):
    """``[identity]``: what the device says it is. ``type = "registers"`` (the first edition):
    ``count`` registers at ``address``, the first compared with ``device_type``; ``uint16`` /
    ``uint32`` / ``string`` (ASCII, ``count`` registers): one value compared with ``expected``
    (none: any reply there names the profile, e.g. a serial number); ``device_id``: function
    0x2B/0x0E object ``object_id`` (1: product code) compared with ``expected``."""

    type: IdentityType = "registers"
    address: int = Field(default=0, ge=0, le=0xFFFE)
    function: Literal[3, 4] = 3
    count: int | None = Field(default=None, ge=1, le=32)
    device_type: int | None = Field(default=None, ge=0, le=0xFFFF)  # expected first register
    expected: int | str | None = None
    object_id: int = Field(default=1, ge=0, le=255)
    # uint16: another register (same function) the device must answer with the same value (a
    # parameter it maps twice, e.g. the SINAMICS V20's firmware version r0018 at 40061 and
    # 40301): a witness when the value itself can be anything
    same_as: int | None = Field(default=None, ge=0, le=0xFFFE)

    @model_validator(mode="after")
    def _fits(self) -> IdentitySpec:
        if self.type != "registers" and self.device_type is not None:
            raise ValueError("identity: device_type is for type \"registers\"; use expected")
        if self.type in ("uint16", "uint32") and not isinstance(self.expected, int | None):
            raise ValueError(f"identity: expected must be an integer for a {self.type}")
        if self.type in ("string", "device_id") and not isinstance(self.expected, str | None):
            raise ValueError(f"identity: expected must be a string for a {self.type}")
        if self.type in ("uint16", "uint32") and self.count is not None:
            raise ValueError(f"identity: count is implied by a {self.type}")
        if self.same_as is not None and self.type != "uint16":
            raise ValueError("identity: same_as is for a uint16")
        if self.same_as is not None and self.same_as == self.address:
            raise ValueError("identity: same_as must be another register than address")
        return self

    def witness_read(self) -> tuple[int, int, int] | None:
        """``(function, same_as, 1)``: the read whose word must equal the identity's."""
        return None if self.same_as is None else (self.function, self.same_as, 1)

    @property
    def registers(self) -> int:
        """Registers one identity read brings (0 for device identification)."""
        if self.type == "device_id":
            return 0
        if self.type in ("uint16", "uint32"):
            return type_width(self.type)
        return self.count if self.count is not None else 2 if self.type == "registers" else 8

    def read(self) -> tuple[int, int, int]:
        """``(function, address, count)`` of the identity read (0x2B, object id, 0 for the
        device identification)."""
        if self.type == "device_id":
            return (0x2B, self.object_id, 0)
        return (self.function, self.address, self.registers)

    def value_of(self, words: Sequence[int], order: WordOrder) -> int | str:
        """What the identity registers say: the first word, the number or the ASCII text."""
        if self.type == "uint32":
            hi, lo = (words[0], words[1]) if order == "high_first" else (words[1], words[0])
            return (hi << 16) | lo
        if self.type == "string":
            text = b"".join(struct.pack(">H", w) for w in words)
            return text.decode("ascii", "replace").strip("\x00 ")
        return words[0]

    def matches(self, said: int | str) -> bool:
        """Whether a device that said ``said`` is this profile's."""
        if self.type == "registers":
            return self.device_type is not None and said == self.device_type
        return self.expected is None or said == self.expected


SAMPLE_VALUES = ("torque_nm", "speed_rad_s", "speed_rpm")  # what a sample record may hold
SAMPLE_HEADER_WIDTH = 2  # the uint32 index of the newest sample, before the records
SAMPLE_INDEX = ValueSpec(address=0, type="uint32")  # that header (in the profile's word order)


class SampleValueSpec(_Strict):
    """``[samples.values.NAME]``: one value of a sample record (its place is the order in the
    file)."""

    type: ValueType
    scale: float = 1.0
    offset: float = 0.0
    unit: str = ""
    description: str = ""

    @model_validator(mode="after")
    def _nonzero_scale(self) -> SampleValueSpec:
        if self.scale == 0:
            raise ValueError("scale must not be 0")
        return self


class SamplesSpec(_Strict):
    """``[samples]``: the sensor's buffer of its recent internal samples (high-rate torque).

    At ``address`` (function ``function``): the index of the newest sample (uint32, the
    profile's word order), then ``depth`` records, newest first, each the ``values`` in file
    order. A read of ``2 + k x record_width`` registers returns the newest ``k`` samples, so a
    master reads every new sample of a tick in one request, and a lost reply is re-read by the
    next one as long as the samples are still in the buffer."""

    address: int = Field(ge=0, le=0xFFFF)
    function: Literal[3, 4] = 3
    depth: int = Field(ge=1, le=MAX_READ_COUNT)
    rate_hz: float | None = Field(default=None, gt=0)  # None: the bench config says it
    description: str = ""
    values: dict[str, SampleValueSpec]

    @model_validator(mode="after")
    def _record(self) -> SamplesSpec:
        for name in self.values:
            if name not in SAMPLE_VALUES:
                raise ValueError(f"samples.values.{name}: not a sample value (it has: "
                                 f"{', '.join(SAMPLE_VALUES)})")
        if "torque_nm" not in self.values:
            raise ValueError("samples.values.torque_nm: required, missing")
        if "speed_rad_s" in self.values and "speed_rpm" in self.values:
            raise ValueError("samples.values: at most one of speed_rad_s, speed_rpm")
        if self.address + self.count - 1 > 0xFFFF:
            raise ValueError(f"samples: {self.count} registers at {self.address:#06x} run past "
                             f"register 0xFFFF")
        return self

    @property
    def record_width(self) -> int:
        """Registers of one sample record."""
        return sum(type_width(v.type) for v in self.values.values())

    @property
    def count(self) -> int:
        """Registers of the whole buffer: the header and ``depth`` records."""
        return SAMPLE_HEADER_WIDTH + self.depth * self.record_width

    def max_per_read(self) -> int:
        """Records one read can bring (125 registers at most, and the buffer's depth)."""
        return min(self.depth, (MAX_READ_COUNT - SAMPLE_HEADER_WIDTH) // self.record_width)

    def value_specs(self) -> dict[str, ValueSpec]:
        """Each record value as a :class:`ValueSpec` at its register offset within a record."""
        specs, at = {}, 0
        for name, v in self.values.items():
            specs[name] = ValueSpec(address=at, type=v.type, function=self.function,
                                    scale=v.scale, offset=v.offset, unit=v.unit)
            at += type_width(v.type)
        return specs


class DeviceSpec(_Strict):
    """``[device]``: name, role, description, where the layout comes from, word order."""

    name: str = Field(min_length=1)
    role: Role
    description: str = ""
    source: str = ""  # where the layout comes from (datasheet, manual, this project)
    word_order: WordOrder = "high_first"
    stopbits: Literal[1, 2] | None = None  # the device's own; None: the line's
    max_registers_per_read: int = Field(default=MAX_READ_COUNT, ge=1, le=MAX_READ_COUNT)
    bridge_gap: int = Field(default=0, ge=0, le=MAX_READ_COUNT)  # unused registers read across


class Profile(_Strict):
    """A whole profile file."""

    device: DeviceSpec
    values: dict[str, ValueSpec]
    identity: IdentitySpec | None = None
    samples: SamplesSpec | None = None

    @model_validator(mode="after")
    def _fits_role_and_no_overlap(self) -> Profile:
        role = self.device.role
        if self.samples is not None and role != "torque_sensor":
            raise ValueError(f"samples: only a torque_sensor has a sample buffer, not a {role}")
        allowed = {*REQUIRED[role], *ONE_OF.get(role, ()), *OPTIONAL[role]}
        lacking = sorted(allowed - set(self.values))
        for name in self.values:  # another value is allowed (and recorded), a typo is not
            close = difflib.get_close_matches(name, lacking, n=1, cutoff=TYPO_CUTOFF)
            if name not in allowed and close:
                raise ValueError(f"values.{name}: not a value of a {role}: did you mean "
                                 f"{close[0]}? (it has: {', '.join(sorted(allowed))})")
        for name in REQUIRED[role]:
            if name not in self.values:
                raise ValueError(f"values.{name}: required for a {role}, missing")
        one_of = ONE_OF.get(role, ())
        if one_of and sum(name in self.values for name in one_of) != 1:
            raise ValueError(f"values: a {role} needs exactly one of {', '.join(one_of)}")
        if role == "temperature" and not any(n.endswith("_c") for n in self.values):
            raise ValueError("values: a temperature role needs a value in degrees Celsius "
                             "(a name ending in _c)")
        for name, value in self.values.items():
            ref = value.scale_register
            if ref is not None and (ref not in self.values or ref == name):
                raise ValueError(f"values.{name}: scale_register {ref!r} is not another "
                                 "value of this profile")
            if ref is not None and self.values[ref].scale_register is not None:
                raise ValueError(f"values.{name}: scale_register {ref!r} is itself scaled by "
                                 "a register")
        taken: dict[tuple[int, int], str] = {}
        for name, spec in self._registers():
            for address in range(spec[1], spec[1] + spec[2]):
                other = taken.setdefault((spec[0], address), name)
                if other != name:
                    raise ValueError(f"{name}: register {address:#06x} (function {spec[0]}) "
                                     f"is also {other}")
        return self

    def _registers(self) -> Iterable[tuple[str, tuple[int, int, int]]]:
        for name, value in self.values.items():
            yield f"values.{name}", (value.function, value.address, value.width)
        if self.identity is not None and self.identity.type != "device_id":
            ident = self.identity
            yield "identity", (ident.function, ident.address, ident.registers)
        if self.samples is not None:
            buffer = self.samples
            yield "samples", (buffer.function, buffer.address, buffer.count)

    @property
    def name(self) -> str:
        return self.device.name

    @property
    def role(self) -> str:
        return self.device.role

    def layout(self) -> tuple[object, ...]:
        """What is on the wire (word order, identity, values), without names and descriptions:
        equal layouts are the same device to a master."""
        values = {name: v.model_dump(exclude={"description", "accuracy"})
                  for name, v in self.values.items()}
        samples = None if self.samples is None else self.samples.model_dump(
            exclude={"description": True, "values": {"__all__": {"description"}}})
        return (self.device.role, self.device.word_order, self.identity, values, samples)

    def needed(self, names: Iterable[str] | None = None) -> list[str]:
        """``names`` (default: every value) and the scale registers they depend on."""
        chosen = list(self.values if names is None else names)
        for name in list(chosen):
            ref = self.values[name].scale_register
            if ref is not None and ref not in chosen:
                chosen.append(ref)
        return chosen

    def read_blocks(self, names: Iterable[str] | None = None) -> tuple[Block, ...]:
        """The fewest block reads covering ``names`` (default: every value) and their scale
        registers: registers of one function in one request when adjacent or at most
        ``bridge_gap`` apart, at most ``max_registers_per_read`` (2000 bits) each."""
        wanted = sorted((self.values[n].function, self.values[n].address, n)
                         for n in self.needed(names))
        device = self.device
        blocks: list[Block] = []
        for function, address, name in wanted:
            width = self.values[name].width
            last = blocks[-1] if blocks else None
            limit = MAX_BIT_COUNT if function in BIT_FUNCTIONS else device.max_registers_per_read
            if last is not None and last.function == function:
                end = last.address + last.count
                count = max(end, address + width) - last.address
                if address - end <= device.bridge_gap and count <= limit:
                    blocks[-1] = Block(function, last.address, count, (*last.names, name))
                    continue
            blocks.append(Block(function, address, width, (name,)))
        return tuple(blocks)

    def scaled_by_register(self) -> bool:
        """Whether a value's scale comes from another register (decoding needs two passes)."""
        return any(v.scale_register is not None for v in self.values.values())


def role_values(profile: Profile) -> list[str]:
    """The profile's values its role names (required, one-of, optional), in file order."""
    role = profile.role
    named = {*REQUIRED[role], *ONE_OF.get(role, ()), *OPTIONAL[role]}
    return [name for name in profile.values if name in named]


@dataclass(frozen=True)
class Block:
    """One read request: function, first address, register count, the values in it."""

    function: int
    address: int
    count: int
    names: tuple[str, ...]


class BadValue(ValueError):
    """A reply word (or pair) that cannot be the value the profile describes."""


class Sentinel(BadValue):
    """A reply that is one of the value's ``invalid`` sentinels: ``meaning`` says what it is
    (e.g. "open circuit"). Not a number: a reader reports the meaning."""

    def __init__(self, name: str, raw: float, meaning: str) -> None:
        self.name, self.raw, self.meaning = name, raw, meaning
        super().__init__(f"{name}: {meaning} (raw {raw:g})")


_STRUCT = {"int16": "h", "uint16": "H", "int32": "i", "uint32": "I", "int64": "q", "uint64": "Q",
           "float32": "f", "float64": "d"}


def _general_decoder(kind: str, order: WordOrder, byte_order: ByteOrder
                     ) -> Callable[[Sequence[int], int], float]:
    """Any type, word order and byte order, through ``struct`` (the slower, general path)."""
    width = type_width(kind)
    words_fmt = struct.Struct(f">{width}H")
    unpack = struct.Struct(f">{_STRUCT[kind]}").unpack
    swap = byte_order == "little"
    low_first = order == "low_first"

    def decode(w: Sequence[int], i: int) -> float:
        part = list(w[i:i + width])
        if low_first:
            part.reverse()
        if swap:
            part = [((x & 0xFF) << 8) | (x >> 8) for x in part]
        return float(unpack(words_fmt.pack(*part))[0])

    return decode


def _raw_decoder(kind: str, order: WordOrder, byte_order: ByteOrder = "big"
                 ) -> Callable[[Sequence[int], int], float]:
    if byte_order != "big" or kind.endswith("64"):
        return _general_decoder(kind, order, byte_order)
    if kind in ("uint16", "bool"):
        return lambda w, i: w[i]
    if kind == "int16":
        return lambda w, i: w[i] - 0x10000 if w[i] & 0x8000 else w[i]
    hi, lo = (0, 1) if order == "high_first" else (1, 0)
    if kind == "float32":
        pack, unpack = struct.Struct(">HH").pack, struct.Struct(">f").unpack
        return lambda w, i: unpack(pack(w[i + hi], w[i + lo]))[0]
    if kind == "uint32":
        return lambda w, i: (w[i + hi] << 16) | w[i + lo]

    def int32(w: Sequence[int], i: int) -> float:
        raw = (w[i + hi] << 16) | w[i + lo]
        return raw - 0x100000000 if raw & 0x80000000 else raw

    return int32


def value_decoder(
    name: str, spec: ValueSpec, order: WordOrder
) -> Callable[[Sequence[int], int], float]:
    """``decode(words, index) -> engineering value`` of one value (its own word order if it
    has one, else ``order``); :class:`Sentinel` for one of its ``invalid`` raw values,
    :class:`BadValue` for a NaN or infinite float or a raw count outside
    ``raw_min``/``raw_max``. A scale from another register is applied by
    :func:`apply_scale_registers` afterwards."""
    raw_of = _raw_decoder(spec.type, spec.word_order or order, spec.byte_order)
    scale, offset = spec.scale, spec.offset
    lo, hi = spec.raw_limits
    is_float = spec.type.startswith("float")
    sentinels = spec.invalid_values()
    if sentinels:
        plain = _plain_decode(name, raw_of, scale, offset, lo, hi, is_float)

        def with_sentinels(words: Sequence[int], index: int) -> float:
            raw = raw_of(words, index)
            meaning = sentinels.get(raw)
            if meaning is not None:
                raise Sentinel(name, raw, meaning)
            return plain(words, index)

        return with_sentinels
    return _plain_decode(name, raw_of, scale, offset, lo, hi, is_float)


def _plain_decode(name: str, raw_of: Callable[[Sequence[int], int], float], scale: float,
                  offset: float, lo: float, hi: float, is_float: bool
                  ) -> Callable[[Sequence[int], int], float]:
    def decode(words: Sequence[int], index: int) -> float:
        raw = raw_of(words, index)
        if not lo <= raw <= hi:  # also false for NaN
            if is_float and not math.isfinite(raw):
                raise BadValue(f"{name}: {raw} is not a number")
            raise BadValue(f"{name}: raw {raw:g} outside [{lo:g}, {hi:g}]")
        return raw * scale + offset

    return decode


def register_scale(profile: Profile, name: str, register_raw: float) -> float:
    """The factor ``name``'s scale register sets: its ``scale_map`` entry for that raw value,
    or ``10^-raw`` (a decimal point); :class:`BadValue` for a raw value it does not know."""
    spec = profile.values[name]
    table = spec.scale_map
    if table is None:
        if register_raw != int(register_raw) or not 0 <= register_raw <= 9:
            raise BadValue(f"{name}: decimal point {spec.scale_register} = {register_raw:g} "
                           "is not 0..9")
        return 10.0 ** -int(register_raw)
    for text, factor in table.items():
        if _raw_key(text, "scale_map") == register_raw:
            return factor
    raise BadValue(f"{name}: {spec.scale_register} = {register_raw:g} is none of the scales "
                   f"the profile knows ({', '.join(table)})")


def apply_scale_registers(profile: Profile, values: dict[str, float]) -> None:
    """Scale, in place, each value whose scale comes from another register, by that register's
    value in ``values`` (read in the same pass): ``raw * scale * factor + offset``."""
    for name, spec in profile.values.items():
        ref = spec.scale_register
        if ref is None or name not in values:
            continue
        register = profile.values[ref]
        register_raw = (values[ref] - register.offset) / register.scale
        factor = register_scale(profile, name, register_raw)
        values[name] = (values[name] - spec.offset) * factor + spec.offset


def bits_of(spec: ValueSpec, value: float) -> dict[str, bool]:
    """The named bits of a word's value."""
    word = int(value)
    return {name: bool(word >> bit & 1) for name, bit in (spec.bits or {}).items()}


def label_of(spec: ValueSpec, value: float) -> str | None:
    """The ``enum`` name of a value, or None for a value it does not name."""
    enum = spec.enum_values()
    return None if enum is None else enum.get(value)


def compile_block(
    profile: Profile, block: Block
) -> Callable[[Sequence[int]], dict[str, float]]:
    """A decoder of one block's reply words into ``{name: engineering value}``."""
    order = profile.device.word_order
    parts = tuple((name, value_decoder(name, profile.values[name], order),
                   profile.values[name].address - block.address) for name in block.names)

    def decode(words: Sequence[int]) -> dict[str, float]:
        return {name: dec(words, index) for name, dec, index in parts}

    return decode


def encode_value(
    spec: ValueSpec, value: float, order: WordOrder, *, clamp: bool
) -> tuple[int, ...]:
    """Engineering value -> register words. ``clamp``: round and clamp to the raw limits (an
    emulator saturating); otherwise :class:`BadValue` if it does not fit (a write)."""
    raw = (value - spec.offset) / spec.scale if math.isfinite(value) else math.nan
    lo, hi = spec.raw_limits
    is_float = spec.type.startswith("float")
    if not is_float:
        raw = round(raw) if math.isfinite(raw) else (0 if clamp else raw)
    if not lo <= raw <= hi:
        if not clamp:
            low, high = sorted((lo * spec.scale + spec.offset, hi * spec.scale + spec.offset))
            raise BadValue(f"{value:g} {spec.unit} outside [{low:g}, {high:g}]".replace(" ]", "]"))
        raw = min(hi, max(lo, raw))
    return raw_words(spec, raw, order)


def value_encoder(spec: ValueSpec, order: WordOrder) -> Callable[[float], tuple[int, ...]]:
    """``encode(value) -> words``: :func:`encode_value` with ``clamp`` (an emulator saturating),
    its spec's lookups worked out once (an emulator encodes its values at every read)."""
    scale, offset = spec.scale, spec.offset
    lo, hi = spec.raw_limits
    is_float = spec.type.startswith("float")
    words_of = _spec_packer(spec, order)
    isfinite = math.isfinite

    def encode(value: float) -> tuple[int, ...]:
        raw = (value - offset) / scale if isfinite(value) else math.nan
        if not is_float:
            raw = round(raw) if isfinite(raw) else 0
        if not lo <= raw <= hi:
            raw = min(hi, max(lo, raw))
        return words_of(raw)

    return encode


def raw_words(spec: ValueSpec, raw: float, order: WordOrder) -> tuple[int, ...]:
    """The register words of a raw value (its own word and byte order, else ``order``)."""
    return _spec_packer(spec, order)(raw)


def _spec_packer(spec: ValueSpec, order: WordOrder) -> Callable[[float], tuple[int, ...]]:
    """The packer of ``spec``'s type and of its word and byte order (else ``order``)."""
    return _packer(spec.type, spec.width, (spec.word_order or order) == "low_first",
                   spec.byte_order == "little")


@functools.cache
def _packer(kind: str, width: int, reverse: bool, swap: bool
            ) -> Callable[[float], tuple[int, ...]]:
    """Raw value -> register words for one type and word and byte order (a few kinds exist:
    each packer is built once)."""
    if kind == "bool":
        return lambda raw: (1 if raw else 0,)
    pack = struct.Struct(f">{_STRUCT[kind]}").pack
    unpack = struct.Struct(f">{width}H").unpack
    is_float = kind.startswith("float")

    def words_of(raw: float) -> tuple[int, ...]:
        words = unpack(pack(raw if is_float else int(raw)))
        if reverse:
            words = words[::-1]
        if swap:
            words = tuple(((w & 0xFF) << 8) | (w >> 8) for w in words)
        return words

    return words_of


# -- loading ------------------------------------------------------------------------------------


def parse_profile(data: Mapping[str, Any], source: str) -> Profile:
    """Validate a parsed TOML document; the first error as a :class:`ProfileError`."""
    try:
        return Profile.model_validate(dict(data))
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(part) for part in first["loc"])
        message = _describe(first)
        if message.startswith(("values", "identity", "samples")) and ": " in message:
            key, _, message = message.partition(": ")
            loc = key if not loc or key.startswith(f"{loc}.") else loc  # the more precise
        raise ProfileError(source, loc or None, message) from None


def load_profile(path: str | Path, source: str | None = None) -> Profile:
    """Read and validate a profile file (:class:`ProfileError` names ``source`` or the path)."""
    where = source or str(path)
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ProfileError(where, None, f"cannot read: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ProfileError(where, None, f"not TOML: {exc}") from None
    return parse_profile(data, where)


def _describe(error: Mapping[str, Any]) -> str:
    kind, given = error["type"], error.get("input")
    if kind == "extra_forbidden":
        return "unknown key"
    if kind == "missing":
        return "required key is missing"
    if kind == "literal_error":
        return f"must be one of {error.get('ctx', {}).get('expected')}, got {given!r}"
    message = str(error.get("msg", kind)).removeprefix("Value error, ")
    return message if isinstance(given, dict) else f"{message}, got {given!r}"
