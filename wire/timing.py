"""How long a Modbus RTU transaction occupies the RS485 line, from byte counts and serial settings.

A character is 11 bits on the wire (start, 8 data, parity or a second stop bit, stop: the Modbus
RTU character), a frame ends after 3.5 characters of silence, and the device needs its turnaround
time before it answers. One transaction is therefore::

    request frame + 3.5 chars + turnaround + reply frame + 3.5 chars

The bench uses this to compute the achievable loop rate; the line emulator uses it to pace replies,
and both the client and the emulator wait out gaps with :func:`pause_until`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

MODBUS_CHARACTER_BITS = 11
FRAME_GAP_CHARACTERS = 3.5
EXCEPTION_REPLY_BYTES = 5
_SPIN_BELOW_S = 0.0006  # waits shorter than this spin; time.sleep overshoots by ~0.1 ms here


def pause_until(deadline: float) -> None:
    """Sleep until ``time.perf_counter()`` reaches ``deadline``, spinning for the last 0.6 ms;
    the spin lets go of the GIL at every turn (``time.sleep(0)``), so that the other threads
    of a simulated bench in one process (the host loop, the world) are not held up by it."""
    while True:
        remaining = deadline - time.perf_counter()
        if remaining <= 0:
            return
        time.sleep(remaining - _SPIN_BELOW_S if remaining > _SPIN_BELOW_S else 0)


@dataclass(frozen=True)
class TransactionSize:
    """Bytes of one request frame and of its normal reply frame (CRC and unit id included)."""

    request_bytes: int
    reply_bytes: int


def read_registers_size(count: int) -> TransactionSize:
    """Function 03/04: 8-byte request, reply of 5 + 2 bytes per register."""
    return TransactionSize(8, 5 + 2 * count)


def write_register_size() -> TransactionSize:
    """Function 06 (one register): request and echo reply are 8 bytes each."""
    return TransactionSize(8, 8)


def write_registers_size(count: int) -> TransactionSize:
    """Function 16: request of 9 + 2 bytes per register, 8-byte reply."""
    return TransactionSize(9 + 2 * count, 8)


def write_coil_size() -> TransactionSize:
    """Function 05 (one coil): request and echo reply are 8 bytes each."""
    return TransactionSize(8, 8)


@dataclass(frozen=True)
class SerialTiming:
    """Wire timing of one RS485 line: baud rate, character size, frame gap, device turnaround."""

    baudrate: int
    bits_per_character: int = MODBUS_CHARACTER_BITS
    gap_characters: float = FRAME_GAP_CHARACTERS
    turnaround_s: float = 0.0

    def __post_init__(self) -> None:
        if self.baudrate <= 0:
            raise ValueError(f"baud rate must be > 0, got {self.baudrate}")
        if self.turnaround_s < 0:
            raise ValueError(f"turnaround must be >= 0 s, got {self.turnaround_s}")

    @property
    def character_s(self) -> float:
        """Seconds one character occupies the line."""
        return self.bits_per_character / self.baudrate

    @property
    def gap_s(self) -> float:
        """The silent interval that ends a frame (3.5 characters)."""
        return self.gap_characters * self.character_s

    def frame_s(self, n_bytes: int) -> float:
        """Seconds to send a frame of ``n_bytes`` characters."""
        return n_bytes * self.character_s

    def transaction_s(self, request_bytes: int, reply_bytes: int) -> float:
        """Line time of one transaction: request, gap, turnaround, reply, gap."""
        return (
            self.frame_s(request_bytes)
            + self.gap_s
            + self.turnaround_s
            + self.frame_s(reply_bytes)
            + self.gap_s
        )

    def transaction_time_s(self, size: TransactionSize) -> float:
        """:meth:`transaction_s` for a :class:`TransactionSize`."""
        return self.transaction_s(size.request_bytes, size.reply_bytes)

    def plan_s(self, plan: tuple[TransactionSize, ...] | list[TransactionSize]) -> float:
        """Line time of a sequence of transactions (e.g. everything one bench tick polls)."""
        return sum(self.transaction_time_s(size) for size in plan)

    def max_rate_hz(self, plan: tuple[TransactionSize, ...] | list[TransactionSize]) -> float:
        """How many times per second the line can carry ``plan`` (the wire limit)."""
        return 1.0 / self.plan_s(plan)
