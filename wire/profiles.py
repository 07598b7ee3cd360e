"""Device profiles: what an RS485 instrument has on the wire, as a TOML file.

A profile names the values of one instrument role (``torque_sensor``, ``load_controller``,
``brake_monitor``) with their register address, read function, type, word order, scale and
offset (``engineering value = raw * scale + offset``), validated strictly: an unknown key, a bad
type, overlapping registers, a value the role requires but the profile lacks, or a raw range
the type cannot hold is a :class:`ProfileError` naming the file and the key. ``docs/devices.md``
describes the format; ``configs/devices/`` holds the shipped profiles.

Reading: :meth:`Profile.read_blocks` groups the values into as few block reads as the layout
allows (adjacent registers of one function in one request) and :func:`compile_block` turns a
block into a decoder of its reply words, which refuses what a device must not say (a NaN or
infinite float32, a raw count outside the profile's ``raw_min``/``raw_max``).
"""

from __future__ import annotations

import math
import struct
import tomllib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

Role = Literal["torque_sensor", "load_controller", "brake_monitor"]
ValueType = Literal["int16", "uint16", "int32", "uint32", "float32"]
WordOrder = Literal["high_first", "low_first"]
MAX_READ_COUNT = 125  # registers in one function 03/04 request

# What each role must have, and what it may have (a name outside both is refused: a typo).
REQUIRED: dict[str, tuple[str, ...]] = {
    "torque_sensor": ("torque_nm",),
    "load_controller": ("mode", "torque_setpoint", "current_setpoint", "status", "alarm_cause",
                        "brake_current", "measured_torque"),
    "brake_monitor": ("coil_current", "coil_temperature", "water_inlet_temperature",
                      "water_outlet_temperature", "water_flow", "status"),
}
ONE_OF: dict[str, tuple[str, ...]] = {"torque_sensor": ("speed_rpm", "speed_rad_s")}
OPTIONAL: dict[str, tuple[str, ...]] = {
    "torque_sensor": ("power_w", "sample_counter", "status"),
    "load_controller": ("torque_ramp", "current_ramp", "pid_kp", "pid_ki", "pid_kd",
                        "speed_alarm", "torque_alarm", "power_alarm", "command",
                        "sample_counter", "heartbeat"),
    "brake_monitor": ("sample_counter", "heartbeat"),
}


class ProfileError(ValueError):
    """A profile file is unreadable or invalid: ``source: key: message``."""

    def __init__(self, source: str, key: str | None, message: str) -> None:
        self.source, self.key, self.message = source, key, message
        super().__init__(f"{source}: {key}: {message}" if key else f"{source}: {message}")


class _Strict(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)


def type_width(kind: str) -> int:
    """Registers a value of ``kind`` occupies (1 or 2)."""
    return 1 if kind.endswith("16") else 2


def type_range(kind: str) -> tuple[float, float]:
    """The raw values ``kind`` can hold (float32: its finite range)."""
    if kind == "float32":
        return (-3.4028234663852886e38, 3.4028234663852886e38)
    bits = 16 * type_width(kind)
    if kind.startswith("int"):
        return (-(1 << (bits - 1)), (1 << (bits - 1)) - 1)
    return (0, (1 << bits) - 1)


class ValueSpec(_Strict):
    """``[values.NAME]``: one value of the instrument."""

    address: int = Field(ge=0, le=0xFFFF)
    type: ValueType
    function: Literal[3, 4] = 3
    scale: float = 1.0
    offset: float = 0.0
    unit: str = ""
    writable: bool = False
    description: str = ""
    raw_min: float | None = None  # the raw counts the device produces; outside = a bad reply
    raw_max: float | None = None

    @model_validator(mode="after")
    def _consistent(self) -> ValueSpec:
        if self.scale == 0:
            raise ValueError("scale must not be 0")
        if self.address + self.width - 1 > 0xFFFF:
            raise ValueError(f"a {self.type} at {self.address:#06x} runs past register 0xFFFF")
        lo, hi = type_range(self.type)
        for key, raw in (("raw_min", self.raw_min), ("raw_max", self.raw_max)):
            if raw is not None and not lo <= raw <= hi:
                raise ValueError(f"{key} = {raw:g} is outside the {self.type} range "
                                 f"[{lo:g}, {hi:g}]")
        if self.raw_min is not None and self.raw_max is not None and self.raw_min >= self.raw_max:
            raise ValueError("raw_min must be below raw_max")
        return self

    @property
    def width(self) -> int:
        return type_width(self.type)

    @property
    def raw_limits(self) -> tuple[float, float]:
        lo, hi = type_range(self.type)
        return (lo if self.raw_min is None else self.raw_min,
                hi if self.raw_max is None else self.raw_max)


class IdentitySpec(_Strict):
    """``[identity]``: registers that say what the device is (type code, firmware)."""

    address: int = Field(ge=0, le=0xFFFE)
    function: Literal[3, 4] = 3
    count: int = Field(default=2, ge=1, le=8)
    device_type: int | None = Field(default=None, ge=0, le=0xFFFF)  # expected first register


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
        for name in self.values:
            if name not in allowed:
                raise ValueError(f"values.{name}: not a value of a {role} (it has: "
                                 f"{', '.join(sorted(allowed))})")
        for name in REQUIRED[role]:
            if name not in self.values:
                raise ValueError(f"values.{name}: required for a {role}, missing")
        one_of = ONE_OF.get(role, ())
        if one_of and sum(name in self.values for name in one_of) != 1:
            raise ValueError(f"values: a {role} needs exactly one of {', '.join(one_of)}")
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
        if self.identity is not None:
            ident = self.identity
            yield "identity", (ident.function, ident.address, ident.count)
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
        values = {name: v.model_dump(exclude={"description"}) for name, v in self.values.items()}
        samples = None if self.samples is None else self.samples.model_dump(
            exclude={"description": True, "values": {"__all__": {"description"}}})
        return (self.device.role, self.device.word_order, self.identity, values, samples)

    def read_blocks(self, names: Iterable[str] | None = None) -> tuple[Block, ...]:
        """The fewest block reads covering ``names`` (default: every value): adjacent registers
        of one function in one request, at most 125 registers each."""
        wanted = sorted((self.values[n].function, self.values[n].address, n)
                         for n in (self.values if names is None else names))
        blocks: list[Block] = []
        for function, address, name in wanted:
            width = self.values[name].width
            last = blocks[-1] if blocks else None
            if (last is not None and last.function == function
                    and last.address + last.count == address
                    and last.count + width <= MAX_READ_COUNT):
                blocks[-1] = Block(function, last.address, last.count + width,
                                   (*last.names, name))
            else:
                blocks.append(Block(function, address, width, (name,)))
        return tuple(blocks)


@dataclass(frozen=True)
class Block:
    """One read request: function, first address, register count, the values in it."""

    function: int
    address: int
    count: int
    names: tuple[str, ...]


class BadValue(ValueError):
    """A reply word (or pair) that cannot be the value the profile describes."""


def _raw_decoder(kind: str, order: WordOrder) -> Callable[[Sequence[int], int], float]:
    if kind == "uint16":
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
    """``decode(words, index) -> engineering value`` of one value; :class:`BadValue` for a NaN
    or infinite float32 or a raw count outside ``raw_min``/``raw_max``."""
    raw_of = _raw_decoder(spec.type, order)
    scale, offset = spec.scale, spec.offset
    lo, hi = spec.raw_limits
    is_float = spec.type == "float32"

    def decode(words: Sequence[int], index: int) -> float:
        raw = raw_of(words, index)
        if not lo <= raw <= hi:  # also false for NaN
            if is_float and not math.isfinite(raw):
                raise BadValue(f"{name}: {raw} is not a number")
            raise BadValue(f"{name}: raw {raw:g} outside [{lo:g}, {hi:g}]")
        return raw * scale + offset

    return decode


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
    if spec.type != "float32":
        raw = round(raw) if math.isfinite(raw) else (0 if clamp else raw)
    if not lo <= raw <= hi:
        if not clamp:
            low, high = sorted((lo * spec.scale + spec.offset, hi * spec.scale + spec.offset))
            raise BadValue(f"{value:g} {spec.unit} outside [{low:g}, {high:g}]".replace(" ]", "]"))
        raw = min(hi, max(lo, raw))
    if spec.type == "float32":
        high, low = struct.unpack(">HH", struct.pack(">f", raw))
    elif spec.width == 1:
        return (int(raw) & 0xFFFF,)
    else:
        word = int(raw) & 0xFFFFFFFF
        high, low = word >> 16, word & 0xFFFF
    return (high, low) if order == "high_first" else (low, high)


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
