"""The torque sensor's buffer of recent internal samples (its profile's ``[samples]``), read
at high rate: each read brings the newest ``k`` samples with their index, and the reader keeps
the ones it has not seen, in order, counting those it missed (an index jump: the samples left
the buffer before a read came). Nothing missed is filled in.

The buffer is usually read on a line of its own (a second port, a higher baud rate), since a
shared 115200 baud line has no room for it; the client is whichever line the config names.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from drivers.errors import BadReply
from drivers.modbus_rtu import ModbusRtuClient
from wire.profiles import (
    SAMPLE_HEADER_WIDTH,
    SAMPLE_INDEX,
    BadValue,
    Profile,
    SamplesSpec,
    value_decoder,
)
from wire.rtu_frames import READ_INPUT
from wire.timing import TransactionSize, read_registers_size

RPM_TO_RAD_S = 2.0 * np.pi / 60.0
IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class NewSamples:
    """The samples a read brought that were not seen before, oldest first, and how many were
    missed before them (index jumps since the previous read)."""

    index: IntArray
    torque_nm: FloatArray
    speed_rad_s: FloatArray
    missed: int
    newest_index: int


class SampleBufferReader:
    """Reads a sensor's ``[samples]`` buffer at ``unit`` on ``client``, ``per_read`` records at
    a time (default: as many as one request carries)."""

    def __init__(self, client: ModbusRtuClient, unit: int, profile: Profile,
                 per_read: int | None = None) -> None:
        if profile.samples is None:
            raise ValueError(f"profile {profile.name} has no [samples] buffer")
        self.client = client
        self.unit = unit
        self.profile = profile
        self.spec: SamplesSpec = profile.samples
        limit = self.spec.max_per_read()
        self.per_read = min(per_read or limit, limit)
        self._count = SAMPLE_HEADER_WIDTH + self.per_read * self.spec.record_width
        order = profile.device.word_order
        self._index = value_decoder("samples index", SAMPLE_INDEX, order)
        self._values = [(name, value_decoder(f"samples.{name}", spec, order), spec.address)
                        for name, spec in self.spec.value_specs().items()]
        # Records of 16-bit values only are decoded as arrays: a 16-bit count is always within
        # its type's range (sample values have no raw_min/raw_max), so none can be bad.
        specs = self.spec.value_specs()
        self._columns = [(name, specs[name].type == "int16", specs[name].scale,
                          specs[name].offset, offset)
                         for name, _, offset in self._values] if all(
            spec.type in ("uint16", "int16") for spec in specs.values()) else None
        self._rpm = "speed_rpm" in self.spec.values
        self._has_speed = self._rpm or "speed_rad_s" in self.spec.values
        self.last_index: int | None = None
        self.missed = 0  # samples missed in total (index jumps)

    def reset(self) -> None:
        """Forget what was seen: the next read starts a new record (nothing counted missed)."""
        self.last_index = None
        self.missed = 0

    def read_size(self) -> TransactionSize:
        """One read's transaction, for the line budget."""
        return read_registers_size(self._count)

    def _words(self) -> Sequence[int]:
        read = (self.client.read_input_registers if self.spec.function == READ_INPUT
                else self.client.read_holding_registers)
        return read(self.unit, self.spec.address, self._count)

    def _decode(self, words: Sequence[int], fresh: int) -> dict[str, FloatArray]:
        """The ``fresh`` newest records of ``words``, oldest first, a column per value
        (:class:`BadValue` for the first value, oldest record first, that cannot be)."""
        width = self.spec.record_width
        if self._columns is not None:
            rows = SAMPLE_HEADER_WIDTH + width * np.arange(fresh - 1, -1, -1, dtype=np.int64)
            array = np.asarray(words, dtype=np.int64)
            decoded: dict[str, FloatArray] = {}
            for name, signed, scale, offset, at in self._columns:
                raw = array[rows + at]
                if signed:
                    raw = np.where(raw & 0x8000, raw - 0x10000, raw)
                decoded[name] = raw * scale + offset
            return decoded
        columns: dict[str, list[float]] = {name: [] for name, _, _ in self._values}
        for row in range(fresh - 1, -1, -1):  # oldest new sample first
            at = SAMPLE_HEADER_WIDTH + row * width
            for name, decode, offset in self._values:
                columns[name].append(decode(words, at + offset))
        return {name: np.asarray(values, dtype=np.float64) for name, values in columns.items()}

    def read(self) -> NewSamples:
        """One read: the new samples since the last read (driver errors as they come;
        :class:`BadReply` for a value the profile says cannot be)."""
        words = self._words()
        try:
            newest = int(self._index(words, 0))
            available = max(0, min(self.per_read, newest))  # index 1 is the first sample
            first_new = newest - available + 1 if self.last_index is None else max(
                self.last_index + 1, newest - available + 1)
            fresh = max(0, newest - first_new + 1)
            columns = self._decode(words, fresh)
        except BadValue as exc:
            raise BadReply(self.client.device_name(self.unit), str(exc), 1) from None
        missed = 0
        if self.last_index is not None and newest < self.last_index:
            raise BadReply(self.client.device_name(self.unit),
                           f"sample index went back from {self.last_index} to {newest}", 1)
        if self.last_index is not None:
            missed = max(0, first_new - self.last_index - 1)
        if fresh or self.last_index is None:
            self.last_index = newest
        self.missed += missed
        torque = np.asarray(columns["torque_nm"], dtype=np.float64)
        if self._has_speed:
            speed = np.asarray(columns["speed_rpm" if self._rpm else "speed_rad_s"],
                               dtype=np.float64)
            if self._rpm:
                speed = speed * RPM_TO_RAD_S
        else:
            speed = np.full(torque.shape, np.nan)
        return NewSamples(np.arange(newest - fresh + 1, newest + 1, dtype=np.int64), torque,
                          speed, missed, newest)
