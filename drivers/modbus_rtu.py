"""The Modbus RTU client on pyserial: one per RS485 line, shared by the instruments on it.

Our own framing rather than a library client (``docs/modbus-transport.md`` gives the benchmark
and the reasons): we need CRC errors, truncated frames and replies from the wrong unit counted
apart from timeouts, a drain after every failed attempt so that a late reply is never taken as
the answer to a later request, and frame timing close enough to the wire limit.

Every transaction: discard stale input, wait out the inter-frame gap, write the request, read
the reply until its expected length or the deadline (the timeout plus the frames' own wire time),
check CRC, unit id, function and content. A failed attempt is counted by kind, the line drained
until silent, and the request retried up to ``retries`` times; then :class:`NoReply` or
:class:`BadReply`. Within :meth:`ModbusRtuClient.deadline` (a tick's bus budget) a call also
ends at the deadline: not sent when its frames cannot fit, each wait (reply, drain) cut to what
is left, no retry past it, then :class:`OutOfTime` (counted ``skipped``, not a failure). An
exception reply raises :class:`ExceptionResponse` at once. A lost port is closed and
:class:`PortError` raised; the next call reopens it by path (a replugged adapter).

A ``peer`` is a device served in the client's own thread (the simulated bench on its virtual
clock): whenever the client waits for input it gives the peer its turn when one is due (just
after a write, when the peer's input is readable, or when the time the peer asked for has
come), which answers what was written and says when it wants the next one; the bytes still
cross the port. A wait with nothing due is one poll of both descriptors.

The drain bounds what "late" can mean: a reply arriving up to ``drain_s`` (default: the
timeout) after its attempt gave up is discarded. RTU has no transaction id, so a reply later
still cannot be told from the answer to a later request; raise ``drain_s`` for devices with
long hiccups (the sensor's sample counter makes a stale value detectable in any case).
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import struct
import termios
import threading
import time
from collections.abc import Callable, Iterator
from typing import Protocol

import serial

from drivers.errors import BadReply, ExceptionResponse, NoReply, OutOfTime, PortError
from drivers.stats import DeviceStats, StatsSnapshot
from wire import rtu_frames as rtu
from wire.crc import crc_ok
from wire.timing import SerialTiming, pause_until

_POLL_ERRORS = select.POLLERR | select.POLLHUP | select.POLLNVAL

_COUNTED_READS = (rtu.READ_COILS, rtu.READ_DISCRETE, rtu.READ_HOLDING, rtu.READ_INPUT)

# Checks the content of a reply whose CRC, unit id and function are good.
Check = Callable[[bytes], bool]


class Peer(Protocol):
    """A device served in the client's own thread (the simulated bench on a virtual clock)."""

    def serve_turn(self) -> float:
        """Answer what has arrived; when the next turn is wanted (``time.perf_counter()``;
        inf: not before more input arrives)."""

    def input_fd(self) -> int:
        """The descriptor the peer's input arrives on (-1: none now): a turn is due when it
        is readable."""


class _Attempt(Exception):
    """A failed attempt, by the name of its statistics counter."""

    def __init__(self, counter: str) -> None:
        self.counter = counter
        super().__init__(counter)


class _ExceptionReply(Exception):
    def __init__(self, code: int) -> None:
        self.code = code
        super().__init__(code)


class ModbusRtuClient:
    """Modbus RTU master on one serial port. Thread-safe: one transaction at a time."""

    def __init__(
        self,
        port: str,
        *,
        baudrate: int = 115200,
        bytesize: int = 8,
        parity: str = "N",
        stopbits: int = 1,
        timeout_s: float = 0.05,
        retries: int = 2,
        drain_s: float | None = None,
        inter_frame_gap: bool = True,
        peer: Peer | None = None,
    ) -> None:
        if timeout_s <= 0:
            raise ValueError(f"timeout must be > 0 s, got {timeout_s}")
        if retries < 0:
            raise ValueError(f"retries must be >= 0, got {retries}")
        self.port = port
        self.serial_settings = {
            "baudrate": baudrate,
            "bytesize": bytesize,
            "parity": parity,
            "stopbits": stopbits,
        }
        self.timeout_s = timeout_s
        self.retries = retries
        self.drain_s = timeout_s if drain_s is None else drain_s
        self.timing = SerialTiming(baudrate)
        self._gap_s = self.timing.gap_s if inter_frame_gap else 0.0
        self._peer = peer
        self._peer_poll: tuple[int, int, select.poll] | None = None  # (own fd, peer fd, poll)
        self._peer_wake = -math.inf  # when the peer wants its next turn (its input wakes it too)
        self._serial: serial.Serial | None = None
        self._fd = -1
        self._poll = select.poll()
        self._lock = threading.Lock()
        self._line_free_at = 0.0
        self._last_rx = 0.0
        self._stats: dict[int, DeviceStats] = {}
        self._names: dict[int, str] = {}
        # unit -> (baud, parity, stop bits) if its own
        self._unit_serial: dict[int, tuple[int, str, int]] = {}
        self._line_serial = (baudrate, parity, stopbits)
        self._current_serial = self._line_serial
        self._deadline = math.inf

    @contextlib.contextmanager
    def deadline(self, at: float) -> Iterator[None]:
        """Calls inside end by ``at`` (``time.perf_counter()``), whatever their timeout and
        retries: :class:`OutOfTime` when no acceptable reply came in time."""
        previous, self._deadline = self._deadline, at
        try:
            yield
        finally:
            self._deadline = previous

    # -- port -------------------------------------------------------------------------------

    @property
    def is_open(self) -> bool:
        return self._serial is not None

    def open(self) -> None:
        """Open the port now (otherwise the first transaction does). Raises :class:`PortError`."""
        with self._lock:
            self._open()

    def close(self) -> None:
        """Close the port; the next transaction reopens it."""
        with self._lock:
            self._close()

    def __enter__(self) -> ModbusRtuClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _open(self, device: str | None = None) -> None:
        if self._serial is not None:
            return
        settings = dict(self.serial_settings)
        parity = settings.pop("parity")
        try:
            port = serial.Serial(port=self.port, timeout=0, **settings)
        except (serial.SerialException, OSError, ValueError, termios.error) as exc:
            raise PortError(device or self.port, f"cannot open: {_reason(exc)}") from None
        try:
            apply_parity(port, str(parity))
        except PortError as exc:
            with contextlib.suppress(serial.SerialException, OSError, termios.error):
                port.close()
            raise PortError(device or self.port, exc.message) from None
        self._serial = port
        self._fd = port.fileno()
        self._poll = select.poll()
        self._poll.register(self._fd, select.POLLIN | _POLL_ERRORS)
        port.reset_input_buffer()

    def _close(self) -> None:
        if self._serial is None:
            return
        with contextlib.suppress(serial.SerialException, OSError):
            self._serial.close()
        self._serial = None
        self._fd = -1
        self._current_serial = self._line_serial

    # -- statistics ---------------------------------------------------------------------------

    def name_unit(self, unit: int, name: str) -> None:
        """Name a unit id for error messages and statistics (done by each instrument driver)."""
        self._names[unit] = name
        self._stats.setdefault(unit, DeviceStats())

    def set_unit_serial(self, unit: int, baudrate: int, parity: str,
                        stopbits: int | None = None) -> None:
        """A unit that talks at its own baud rate, parity (and stop bits): the port is switched
        to them for its transactions (and back for the others)."""
        stop = self._line_serial[2] if stopbits is None else stopbits
        if (baudrate, parity, stop) != self._line_serial:
            self._unit_serial[unit] = (baudrate, parity, stop)

    def _switch_serial(self, unit: int) -> None:
        wanted = self._unit_serial.get(unit, self._line_serial)
        if wanted == self._current_serial or self._serial is None:
            return
        baudrate, parity, stopbits = wanted
        try:
            apply_serial(self._serial, baudrate, stopbits, parity)
        except PortError as exc:
            raise PortError(self.device_name(unit), exc.message) from None
        self.timing = SerialTiming(baudrate)
        if self._gap_s:
            self._gap_s = self.timing.gap_s
        self._current_serial = wanted

    def device_name(self, unit: int) -> str:
        name = self._names.get(unit, "device")
        return f"{name} (unit {unit}) on {self.port}"

    def stats(self, unit: int) -> StatsSnapshot:
        """Statistics of one unit id (all zero before its first transaction)."""
        return self._unit_stats(unit).snapshot()

    def _unit_stats(self, unit: int) -> DeviceStats:
        stats = self._stats.get(unit)
        if stats is None:
            stats = self._stats[unit] = DeviceStats()
        return stats

    def all_stats(self) -> dict[int, StatsSnapshot]:
        return {unit: s.snapshot() for unit, s in sorted(self._stats.items())}

    # -- functions ----------------------------------------------------------------------------

    def read_holding_registers(self, unit: int, address: int, count: int) -> tuple[int, ...]:
        """Function 03: ``count`` 16-bit registers from ``address``."""
        return self._read(unit, rtu.READ_HOLDING, address, count)

    def read_input_registers(self, unit: int, address: int, count: int) -> tuple[int, ...]:
        """Function 04: ``count`` 16-bit input registers from ``address``."""
        return self._read(unit, rtu.READ_INPUT, address, count)

    def read_coils(self, unit: int, address: int, count: int) -> tuple[int, ...]:
        """Function 01: ``count`` coils (0/1) from ``address``."""
        return self._read_bits(unit, rtu.READ_COILS, address, count)

    def read_discrete_inputs(self, unit: int, address: int, count: int) -> tuple[int, ...]:
        """Function 02: ``count`` discrete inputs (0/1) from ``address``."""
        return self._read_bits(unit, rtu.READ_DISCRETE, address, count)

    def read_device_identification(self, unit: int, object_id: int) -> str:
        """Function 0x2B/0x0E (read code 4): one identification object as text (ASCII)."""
        request = rtu.device_id_request(unit, object_id)

        def one_object(reply: bytes) -> bool:
            return (reply[2] == rtu.READ_DEVICE_ID and reply[7] >= 1 and reply[8] == object_id
                    and len(reply) == 12 + reply[9])

        reply = self._transact(unit, request, rtu.MEI, 12 + 32, one_object)  # a guess of its size
        return reply[10 : 10 + reply[9]].decode("ascii", "replace")

    def read(self, unit: int, function: int, address: int, count: int) -> tuple[int, ...]:
        """Read by function code 01, 02, 03 or 04."""
        if function in (rtu.READ_COILS, rtu.READ_DISCRETE):
            return self._read_bits(unit, function, address, count)
        if function in (rtu.READ_HOLDING, rtu.READ_INPUT):
            return self._read(unit, function, address, count)
        raise ValueError(f"read by function {function} (1..4)")

    def write_register(self, unit: int, address: int, value: int) -> None:
        """Function 06: one 16-bit register (the device echoes it)."""
        request = rtu.write_register_request(unit, address, value)
        self._transact(unit, request, rtu.WRITE_REGISTER, 8, lambda reply: reply == request)

    def write_registers(self, unit: int, address: int, values: tuple[int, ...]) -> None:
        """Function 16: consecutive 16-bit registers in one transaction."""
        if not 1 <= len(values) <= rtu.MAX_WRITE_COUNT:
            raise ValueError(f"write of {len(values)} registers (1..{rtu.MAX_WRITE_COUNT})")
        request = rtu.write_registers_request(unit, address, tuple(values))
        echo = request[:6]
        self._transact(unit, request, rtu.WRITE_REGISTERS, 8, lambda reply: reply[:6] == echo)

    def write_coil(self, unit: int, address: int, on: bool) -> None:
        """Function 05: one coil on or off (the device echoes it)."""
        request = rtu.write_coil_request(unit, address, on)
        self._transact(unit, request, rtu.WRITE_COIL, 8, lambda reply: reply == request)

    def _read(self, unit: int, function: int, address: int, count: int) -> tuple[int, ...]:
        if not 1 <= count <= rtu.MAX_READ_COUNT:
            raise ValueError(f"read of {count} registers (1..{rtu.MAX_READ_COUNT})")
        request = rtu.read_request(unit, function, address, count)
        reply = self._transact(
            unit, request, function, rtu.reply_length(function, count),
            lambda reply: reply[2] == 2 * count,
        )
        return struct.unpack(f">{count}H", reply[3 : 3 + 2 * count])

    def _read_bits(self, unit: int, function: int, address: int, count: int) -> tuple[int, ...]:
        if not 1 <= count <= rtu.MAX_BIT_COUNT:
            raise ValueError(f"read of {count} bits (1..{rtu.MAX_BIT_COUNT})")
        request = rtu.read_request(unit, function, address, count)
        n_bytes = (count + 7) // 8
        reply = self._transact(unit, request, function, rtu.reply_length(function, count),
                               lambda reply: reply[2] == n_bytes)
        return rtu.bits_of_reply(reply, count)

    # -- the transaction ----------------------------------------------------------------------

    def _transact(
        self, unit: int, request: bytes, function: int, reply_len: int, content_ok: Check
    ) -> bytes:
        if not 1 <= unit <= 247:
            raise ValueError(f"unit id {unit} (1..247)")
        with self._lock:
            stats = self._unit_stats(unit)
            stats.count("transactions")
            try:
                return self._attempts(unit, request, function, reply_len, content_ok, stats)
            except PortError:
                stats.count("port_errors")
                stats.count("failures")
                raise
            except OutOfTime:
                stats.count("skipped")
                raise
            except (NoReply, BadReply, ExceptionResponse):
                stats.count("failures")
                raise

    def _attempts(
        self,
        unit: int,
        request: bytes,
        function: int,
        reply_len: int,
        content_ok: Check,
        stats: DeviceStats,
    ) -> bytes:
        if self._serial is None:
            self._open(self.device_name(unit))
        if self._unit_serial:
            self._switch_serial(unit)
        started = time.perf_counter()
        wire_s = self.timing.frame_s(len(request) + reply_len)
        last = "timeouts"
        attempts = 1 + self.retries
        deadline = self._deadline
        for attempt in range(attempts):
            left = deadline - max(time.perf_counter(), self._line_free_at)
            if left < wire_s:  # the frames cannot be through in time: do not start
                raise OutOfTime(self.device_name(unit), f"out of time after {attempt} "
                                "attempt(s) (the tick's bus budget)", attempt)
            if attempt:
                stats.count("retries")
            try:
                self._discard_pending(stats)
                pause_until(self._line_free_at)
                self._write(request)
                wait = min(self.timeout_s + wire_s, deadline - time.perf_counter())
                reply = self._read_reply(unit, function, reply_len, wait)
                self._line_free_at = self._last_rx + self._gap_s
                if not content_ok(reply):
                    raise _Attempt("malformed")
            except _ExceptionReply as exc:
                stats.count("exceptions")
                raise ExceptionResponse(self.device_name(unit), function, exc.code) from None
            except _Attempt as failed:
                last = failed.counter
                stats.count(last)
                self._drain(stats)
                continue
            except OSError as exc:
                self._close()
                raise PortError(self.device_name(unit), f"port lost: {_reason(exc)}") from None
            stats.record_latency(time.perf_counter() - started)
            return reply
        device = self.device_name(unit)
        if last == "timeouts":
            raise NoReply(device, f"no reply after {attempts} attempt(s)", attempts)
        reason = last.replace("_", " ").removesuffix("s")
        raise BadReply(device, f"bad reply after {attempts} attempt(s) (last: {reason})", attempts)

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
        self._peer_wake = -math.inf  # a peer has input now: its turn comes first

    def _read_reply(self, unit: int, function: int, reply_len: int, timeout_s: float) -> bytes:
        deadline = time.perf_counter() + timeout_s
        buf = bytearray()
        need = 3
        while True:
            if len(buf) >= 3:
                if buf[1] == function | 0x80:
                    need = 5
                elif function in _COUNTED_READS and buf[1] == function:
                    need = 5 + buf[2]
                elif function == rtu.MEI and buf[1] == function:
                    need = 12 + buf[9] if len(buf) >= 10 else 10
                else:
                    need = reply_len
            if len(buf) >= need:
                break
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                raise _Attempt("truncated" if buf else "timeouts")
            self._read_available(buf, remaining)
        frame = bytes(buf[:need])
        if not crc_ok(frame):
            raise _Attempt("crc_errors")
        if frame[0] != unit:
            raise _Attempt("unit_mismatches")
        if frame[1] == function | 0x80:
            raise _ExceptionReply(frame[2])
        if frame[1] != function:
            raise _Attempt("malformed")
        return frame

    def _read_available(self, buf: bytearray, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for input and append it; False if none came. With a peer,
        the wait also wakes for the peer's input, and gives the peer its turns."""
        if self._peer is None:
            events = self._poll.poll(max(timeout_s, 0.0) * 1000.0)
            return bool(events) and self._read_event(buf, events[0][1])
        peer = self._peer
        end = time.perf_counter() + max(timeout_s, 0.0)
        while True:
            due = self._peer_wake <= time.perf_counter()  # its turn (by input or by time)
            if due:
                self._peer_wake = peer.serve_turn()
            wait_s = min(end, self._peer_wake) - time.perf_counter()
            events = self._both_poll(peer.input_fd()).poll(max(wait_s, 0.0) * 1000.0)
            for fd, event in events:
                if fd == self._fd:
                    return self._read_event(buf, event)
            if events and not due:  # the peer's input: its turn at once, then the port again
                self._peer_wake = -math.inf
                continue
            if time.perf_counter() >= end:
                return False

    def _both_poll(self, peer_fd: int) -> select.poll:
        """A poll of the port and of the peer's input."""
        if self._peer_poll is None or self._peer_poll[:2] != (self._fd, peer_fd):
            both = select.poll()
            both.register(self._fd, select.POLLIN | _POLL_ERRORS)
            if peer_fd >= 0:
                both.register(peer_fd, select.POLLIN)
            self._peer_poll = (self._fd, peer_fd, both)
        return self._peer_poll[2]

    def _read_event(self, buf: bytearray, event: int) -> bool:
        """Read what the port's poll ``event`` says is there (OSError for a lost port)."""
        if event & _POLL_ERRORS and not event & select.POLLIN:
            raise OSError("device hung up")
        self._last_rx = time.perf_counter()
        chunk = os.read(self._fd, 4096)
        if not chunk:
            raise OSError("end of file on the port")
        buf += chunk
        return True

    def _discard_pending(self, stats: DeviceStats) -> None:
        junk = bytearray()
        while self._read_available(junk, 0.0):
            pass
        if junk:
            stats.count("drained_bytes", len(junk))

    def _drain(self, stats: DeviceStats) -> None:
        """Discard input until the line has been silent for ``drain_s`` (a late reply included)."""
        junk = bytearray()
        give_up = min(time.perf_counter() + max(1.0, 10 * self.drain_s), self._deadline)
        try:
            while self._read_available(junk, min(self.drain_s, give_up - time.perf_counter())) \
                    and time.perf_counter() < give_up:
                pass
        except OSError:
            pass  # the next write or read reports the lost port
        if junk:
            stats.count("drained_bytes", len(junk))
        self._line_free_at = time.perf_counter() + self._gap_s


def apply_parity(port: serial.Serial, parity: str) -> None:
    """Set ``parity`` on an open port, or :class:`PortError` in one line.

    A Linux pseudo-terminal refuses even parity when it is set straight from none (``tcsetattr``:
    EINVAL, a ``termios.error``, not an ``OSError``) yet accepts it from odd parity: so a refused
    change is retried through odd parity, which is also harmless on a real tty (nothing is sent
    in between). A pty carries no parity bits either way (and clears ``PARENB`` from its
    termios); a real adapter does."""
    if port.parity == parity:
        return
    try:
        port.parity = parity
        return
    except (serial.SerialException, OSError, ValueError, termios.error) as exc:
        first = exc
    if parity == serial.PARITY_EVEN:
        try:
            port.parity = serial.PARITY_ODD
            port.parity = serial.PARITY_EVEN
            return
        except (serial.SerialException, OSError, ValueError, termios.error):
            pass
    raise PortError(port.port or "port", f"cannot set parity {parity} at {port.baudrate} "
                                         f"baud: {_reason(first)}")


_SETTING_ERRORS = (serial.SerialException, OSError, ValueError, termios.error)


def apply_serial(port: serial.Serial, baudrate: int, stopbits: int, parity: str) -> None:
    """Switch an open port to ``baudrate``, ``stopbits`` and ``parity`` (each only if it
    differs), or :class:`PortError` in one line. A pty at even parity may refuse another change
    (EINVAL) that it accepts at odd parity: such a change is made through odd parity."""
    for name, value in (("baudrate", baudrate), ("stopbits", stopbits)):
        if getattr(port, name) == value:
            continue
        try:
            setattr(port, name, value)
            continue
        except _SETTING_ERRORS as exc:
            first = exc
        try:
            if port.parity != serial.PARITY_EVEN:
                raise first
            port.parity = serial.PARITY_ODD
            setattr(port, name, value)
            port.parity = serial.PARITY_EVEN
        except _SETTING_ERRORS:
            what = f"{value} baud" if name == "baudrate" else f"{value} stop bit(s)"
            raise PortError(port.port or "port", f"cannot set {what}: {_reason(first)}") from None
    apply_parity(port, parity)


def _reason(exc: BaseException) -> str:
    if isinstance(exc, termios.error) and exc.args and isinstance(exc.args[0], int):
        return os.strerror(exc.args[0])
    code = getattr(exc, "errno", None)
    if isinstance(code, int) and code > 0:
        return os.strerror(code)
    text = str(exc) or type(exc).__name__
    return text.splitlines()[0]
