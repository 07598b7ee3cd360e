"""Reading a device profile's values: its block reads (as few as the layout allows), decoded to
engineering values; the torque sensor driver, ``bench probe`` and the bench's extra instruments
all read through this.

A block of coils or discrete inputs (functions 01/02) is read as bits, the others as registers.
A value whose scale comes from another register (a decimal point, a resolution) is scaled after
the pass that read both. A value that is one of its profile's ``invalid`` sentinels is reported
by its meaning (``read_each``: in ``invalid``), never as a number.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

from drivers.errors import BadReply, DriverError
from drivers.modbus_rtu import ModbusRtuClient
from wire.profiles import (
    BadValue,
    Block,
    Profile,
    Sentinel,
    apply_scale_registers,
    compile_block,
    register_scale,
    value_decoder,
)
from wire.rtu_frames import READ_COILS, READ_DISCRETE, READ_HOLDING, READ_INPUT
from wire.timing import TransactionSize, read_registers_size

Read = Callable[[int, int, int], tuple[int, ...]]
Decoder = Callable[[Sequence[int]], dict[str, float]]


@dataclass
class Reading:
    """One pass over a profile: the values read, each failure's message, each sentinel's
    meaning (``invalid``: e.g. ``{"channel_3_c": "open circuit"}``)."""

    values: dict[str, float] = field(default_factory=dict)
    errors: dict[str, str] = field(default_factory=dict)
    invalid: dict[str, str] = field(default_factory=dict)


class ProfileReader:
    """The values of ``profile`` (or those of ``names``) at ``unit`` on ``client``."""

    def __init__(self, client: ModbusRtuClient, unit: int, profile: Profile,
                 names: Iterable[str] | None = None) -> None:
        self.client = client
        self.unit = unit
        self.profile = profile
        self.blocks: tuple[Block, ...] = profile.read_blocks(names)
        self._reads: list[tuple[Read, int, int, Decoder]] = [
            (self._read_function(b.function), b.address, b.count, compile_block(profile, b))
            for b in self.blocks
        ]
        self._scaled = profile.scaled_by_register()

    def _read_function(self, function: int) -> Read:
        client = self.client
        direct = {READ_HOLDING: client.read_holding_registers,
                  READ_INPUT: client.read_input_registers,
                  READ_COILS: client.read_coils, READ_DISCRETE: client.read_discrete_inputs}
        return direct[function]

    def read_values(self) -> dict[str, float]:
        """Every value by name; :class:`BadReply` for a value the profile says cannot be (a NaN
        float, a raw count out of its range, a sentinel), driver errors as they come."""
        values: dict[str, float] = {}
        unit = self.unit
        try:
            for read, address, count, decode in self._reads:
                values.update(decode(read(unit, address, count)))
            if self._scaled:
                apply_scale_registers(self.profile, values)
        except BadValue as exc:
            raise BadReply(self.client.device_name(unit), str(exc), 1) from None
        return values

    def read_each(self) -> tuple[dict[str, float], dict[str, str]]:
        """Every value that could be read, and an error message for each that could not (a
        failed transaction fails all of its block's values; a sentinel is an error here, by its
        meaning: :meth:`read_all` keeps them apart)."""
        reading = self.read_all()
        errors = dict(reading.errors)
        for name, meaning in reading.invalid.items():
            errors.setdefault(name, f"{self.client.device_name(self.unit)}: {name}: {meaning}")
        return reading.values, errors

    def read_all(self) -> Reading:
        """One pass: values, failures and sentinels apart (see :class:`Reading`)."""
        reading = self.read_blocks(range(len(self.blocks)))
        self.finish(reading)
        return reading

    def read_blocks(self, indices: Iterable[int], into: Reading | None = None) -> Reading:
        """The blocks ``indices`` (of :attr:`blocks`) decoded into ``into`` (or a new
        :class:`Reading`), scales set by registers not yet applied (:meth:`finish`): a pass
        spread over several ticks, one block each."""
        reading = into if into is not None else Reading()
        profile = self.profile
        order = profile.device.word_order
        device = self.client.device_name(self.unit)
        for index in indices:
            block = self.blocks[index]
            read, address, count, _ = self._reads[index]
            try:
                words = read(self.unit, address, count)
            except DriverError as exc:
                reading.errors.update(dict.fromkeys(block.names, str(exc)))
                continue
            for name in block.names:
                spec = profile.values[name]
                try:
                    reading.values[name] = value_decoder(name, spec, order)(
                        words, spec.address - address)
                except Sentinel as exc:
                    reading.invalid[name] = exc.meaning
                except BadValue as exc:
                    reading.errors[name] = f"{device}: {exc}"
        return reading

    def finish(self, reading: Reading) -> None:
        """Apply the scales set by registers to a complete pass."""
        if self._scaled:
            self._scale(reading, self.client.device_name(self.unit))

    def _scale(self, reading: Reading, device: str) -> None:
        for name, spec in self.profile.values.items():
            ref = spec.scale_register
            if ref is None or name not in reading.values:
                continue
            if ref not in reading.values:
                del reading.values[name]
                reading.errors.setdefault(name, f"{device}: {name}: its scale register {ref} "
                                                "was not read")
                continue
            register = self.profile.values[ref]
            raw = (reading.values[ref] - register.offset) / register.scale
            try:
                factor = register_scale(self.profile, name, raw)
            except BadValue as exc:
                del reading.values[name]
                reading.errors[name] = f"{device}: {exc}"
                continue
            reading.values[name] = (reading.values[name] - spec.offset) * factor + spec.offset

    def read_plan(self) -> tuple[TransactionSize, ...]:
        """The transactions of one :meth:`read_values`."""
        return tuple(read_registers_size(b.count) if b.function > READ_DISCRETE
                     else TransactionSize(8, 5 + (b.count + 7) // 8) for b in self.blocks)
