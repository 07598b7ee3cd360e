"""One RS485 line on a pseudo-terminal pair, with several instruments at their unit ids.

The master end of the pty is ours; the slave end is the "adapter" a Modbus master opens, via a
stable symlink (``path``) so that an unplugged and replugged line keeps its name. Requests are
framed by length (a pty delivers bytes without timing), answered from the ``World`` at that
moment, and, with wire timing, paced as a real line at the configured baud rate would be:

    request frame, 3.5 characters, turnaround, reply frame, 3.5 characters before the next.

Faults (``sim.faults``) are looked up in world time. A serving thread answers requests;
:meth:`Rs485LineEmulator.update` applies world-time changes (unplug/replug, alarms) and is
called by that thread and, for deterministic virtual-clock runs, by
:meth:`sim.emulators.EmulatedBench.step` after each ``world.advance``. The world is seen through
:class:`sim.emulators.WorldView`.
A reply is worked out under the line's lock; its wire time and delay are waited out without it,
so ``update`` (the real-time world's thread) never waits for a reply on the wire. If the serving
thread fails, the exception is logged and kept in ``error``: the owner asks for it.

On the virtual clock the line needs no thread of its own: :meth:`Rs485LineEmulator.open` opens
the pty only, and the master's client gives the line its turn whenever it waits for input
(:meth:`Rs485LineEmulator.serve_turn`, the client's ``peer``, woken by input on
:meth:`Rs485LineEmulator.input_fd`), in the client's thread. The bytes
still cross the pty, framed and answered by the same code; what goes is the thread hand-off of
every transaction (two wake-ups, each a scheduler's latency on a loaded machine).
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import select
import shutil
import tempfile
import termios
import threading
import time
import tty
from collections.abc import Callable, Mapping
from pathlib import Path

from sim.emulators.fault_schedule import FaultSchedule, ReplyAction, faulty_reply
from sim.emulators.instruments import DeviceRefusal, EmulatedInstrument
from sim.emulators.world_view import WorldView
from wire import rtu_frames as rtu
from wire.timing import SerialTiming, pause_until

_log = logging.getLogger(__name__)
IDLE_POLL_S = 0.005
_UPDATE_UNDER_TRAFFIC_S = 0.05
_SPEEDS = {getattr(termios, f"B{rate}"): rate for rate in (
    1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600)
    if hasattr(termios, f"B{rate}")}
_PARTIAL_FRAME_S = 0.02  # bytes of an incomplete frame older than this are dropped


class Rs485LineEmulator:
    """Serves ``instruments`` (unit id -> instrument) from ``world`` on a pty pair."""

    def __init__(
        self,
        world: WorldView,
        instruments: Mapping[int, EmulatedInstrument],
        *,
        timing: SerialTiming | None = None,
        faults: FaultSchedule | None = None,
        link: str | Path | None = None,
        bauds: Mapping[int, int] | None = None,
        fault_names: Mapping[int, str] | None = None,
    ) -> None:
        self.world = world
        # unit -> the device name its faults are looked up by (default: the instrument's name;
        # the sensor's own sample port is "sensor_samples")
        self.fault_names = dict(fault_names or {})
        # unit -> the baud rate it talks at: a master at another rate (the pty's termios) is
        # heard as noise and gets no reply. None: every rate is understood. (Linux ptys do not
        # keep the parity bit, so parity cannot be checked this way.)
        self.bauds = dict(bauds or {})
        self.instruments = dict(instruments)
        self.timing = timing
        self.faults = faults or FaultSchedule()
        self._own_dir: Path | None = None
        if link is None:
            self._own_dir = Path(tempfile.mkdtemp(prefix="iwm-bench-"))
            link = self._own_dir / "rs485"
        self.path = str(link)
        self.counts = dict.fromkeys(
            ("requests", "replies", "ignored", "bad_frames", "faulted", "plugs", "unplugs",
             "wrong_baud"), 0
        )
        self._lock = threading.RLock()
        self._master = -1
        self._slave = -1
        self._generation = 0
        self._manually_unplugged = False
        self._line_free_at = 0.0
        self._frozen: dict[int, dict[int, int]] = {}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None  # what stopped the serving thread, if anything
        # serving in the client's thread (open, serve_turn): input so far, the reply owed
        self._in_caller = False
        self._turn_generation = -1
        self._turn_poller = select.poll()
        self._turn_rx = bytearray()
        self._turn_rx_at = 0.0
        self._turn_owed: tuple[bytes, float] | None = None
        # called (no lock held) before the serving thread takes newly arrived bytes: the
        # real-time world steps to the wall clock then (``RealTimeWorld.catch_up``)
        self.before_requests: Callable[[], None] | None = None
        # the serving thread's poll when idle: its own ``update`` between requests (a
        # real-time world's steps update the line too, and set this longer)
        self.idle_poll_s = IDLE_POLL_S

    # -- life cycle ---------------------------------------------------------------------------

    def start(self) -> Rs485LineEmulator:
        """Open the pty pair (unless unplugged by a fault now) and start serving."""
        self.error = None
        self._in_caller = False
        self.update()
        self._stop.clear()
        self._thread = threading.Thread(target=self._serve_forever, name="rs485-line", daemon=True)
        self._thread.start()
        return self

    def open(self) -> Rs485LineEmulator:
        """Open the pty pair (unless unplugged by a fault now) without a serving thread: the
        master's client serves the line in its own thread (:meth:`serve_turn`)."""
        self.error = None
        self._in_caller = True
        self.update()
        return self

    def stop(self) -> None:
        """Stop serving, close the pty pair and remove the path (always safe to call)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        with self._lock:
            self._close_pty()
        if self._own_dir is not None:
            shutil.rmtree(self._own_dir, ignore_errors=True)

    def __enter__(self) -> Rs485LineEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def device(self) -> str | None:
        """The pty slave's own name (``/dev/pts/N``), None while unplugged."""
        with self._lock:
            return os.ttyname(self._slave) if self._slave >= 0 else None

    @property
    def plugged(self) -> bool:
        return self._master >= 0

    # -- plugging -----------------------------------------------------------------------------

    def unplug(self) -> None:
        """Pull the adapter: the pty pair is closed and the path disappears."""
        with self._lock:
            self._manually_unplugged = True
            self._close_pty()

    def replug(self) -> None:
        """Plug it back: a new pty pair behind the same path (unless a fault holds it out)."""
        with self._lock:
            self._manually_unplugged = False
        self.update()

    def _open_pty(self) -> None:
        link = Path(self.path)
        if link.exists() and not link.is_symlink():
            raise FileExistsError(f"{self.path} exists and is not a symlink: not replacing it")
        if not link.parent.is_dir():
            raise FileNotFoundError(f"{link.parent} is not a directory")
        master, slave = os.openpty()
        tty.setraw(slave)  # at once: in cooked mode 0x03 is Ctrl-C and 0x0A becomes CR LF
        self._master, self._slave = master, slave
        self._generation += 1
        tmp = f"{self.path}.{os.getpid()}.tmp"
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        os.symlink(os.ttyname(slave), tmp)
        os.replace(tmp, self.path)
        self.counts["plugs"] += 1

    def _close_pty(self) -> None:
        if self._master < 0:
            return
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.path)
        for fd in (self._master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)
        self._master = self._slave = -1
        self._generation += 1
        self._frozen.clear()
        self.counts["unplugs"] += 1

    # -- world time -----------------------------------------------------------------------------

    def update(self) -> None:
        """Apply what world time says now: unplug/replug faults, instruments' alarm checks."""
        t = self.world.time_s
        with self._lock:
            out = self._manually_unplugged or self.faults.active("rs485", "unplug", t) is not None
            if out and self._master >= 0:
                self._close_pty()
            elif not out and self._master < 0:
                self._open_pty()
        with self.world.lock:
            for instrument in self.instruments.values():
                instrument.update(self.world, t, self.faults)

    # -- serving --------------------------------------------------------------------------------

    def _serve_forever(self) -> None:
        try:
            self._serve_loop()
        except BaseException as exc:  # kept for the owner (``error``), and said at once
            self.error = exc
            _log.error("RS485 line emulator on %s stopped: %s: %s", self.path,
                       type(exc).__name__, exc, exc_info=exc)

    def _serve_loop(self) -> None:
        buffer = bytearray()
        last_rx = 0.0
        generation = -1
        poller = select.poll()
        next_update = 0.0
        events: list[tuple[int, int]] = []
        while not self._stop.is_set():
            # World-time changes when idle, or at least every 50 ms under continuous traffic
            # (never between a reply and the next request: that would delay the master).
            if not events or time.perf_counter() >= next_update:
                self.update()
                next_update = time.perf_counter() + _UPDATE_UNDER_TRAFFIC_S
            with self._lock:
                if self._generation != generation:
                    generation = self._generation
                    buffer.clear()
                    poller = select.poll()
                    if self._master >= 0:
                        poller.register(self._master, select.POLLIN)
                master = self._master
            if master < 0:
                events = []
                self._stop.wait(IDLE_POLL_S)
                continue
            events = poller.poll(self.idle_poll_s * 1000)
            if events and self.before_requests is not None:
                self.before_requests()
            woke = time.perf_counter()
            with self._lock:
                if self._generation != generation:
                    continue
                if events:
                    try:
                        chunk = os.read(master, 4096)
                    except OSError:
                        chunk = b""
                    if chunk:
                        buffer += chunk
                        last_rx = woke
            self._take_frames(buffer, last_rx, generation)

    def serve_turn(self) -> float:
        """The line's turn in the caller's thread (opened by :meth:`open`): take what the master
        wrote, answer its complete frames one after the other, each sent once its time has come
        (wire timing, late-reply faults). Returns when the line wants its next turn
        (``time.perf_counter()``; inf: never, it stopped or is not served this way). A failure
        is logged and kept in ``error``, as the serving thread's would be."""
        if not self._in_caller or self.error is not None:
            return math.inf
        try:
            with self._lock:
                return self._turn()
        except Exception as exc:
            self.error = exc
            _log.error("RS485 line emulator on %s stopped: %s: %s", self.path,
                       type(exc).__name__, exc, exc_info=exc)
            return math.inf

    def input_fd(self) -> int:
        """The pty master, on which requests arrive (-1 while unplugged, stopped or served by
        the thread): the client's next :meth:`serve_turn` is due when it is readable."""
        if not self._in_caller or self.error is not None:
            return -1
        return self._master

    def _turn(self) -> float:
        if self._generation != self._turn_generation:  # plugged or unplugged since
            self._turn_generation = self._generation
            self._turn_rx.clear()
            self._turn_owed = None
            self._turn_poller = select.poll()
            if self._master >= 0:
                self._turn_poller.register(self._master, select.POLLIN)
        if self._master < 0:
            return math.inf  # unplugged: nothing is heard
        if self._turn_poller.poll(0):
            try:
                chunk = os.read(self._master, 4096)
            except OSError:
                chunk = b""
            if chunk:
                self._turn_rx += chunk
                self._turn_rx_at = time.perf_counter()
        while True:
            if self._turn_owed is None:
                self._turn_owed = self._next_reply(self._turn_rx, self._turn_rx_at)
                if self._turn_owed is None:  # more input wakes the client (input_fd)
                    partial = bool(self._turn_rx)  # dropped once old: look again then
                    return time.perf_counter() + _PARTIAL_FRAME_S if partial else math.inf
            frame, send_at = self._turn_owed
            if time.perf_counter() < send_at:
                return send_at
            self._turn_owed = None
            self._write_reply(frame, send_at)

    def _take_frames(self, buffer: bytearray, arrival: float, generation: int) -> None:
        """Answer the complete frames of ``buffer``, one after the other: each reply is worked
        out under the lock, its wire time waited out without it (``update`` goes on meanwhile)."""
        while True:
            with self._lock:
                if self._generation != generation:
                    return
                outgoing = self._next_reply(buffer, arrival)
            if outgoing is None:
                return
            self._send(*outgoing, generation)

    def _next_reply(self, buffer: bytearray, arrival: float) -> tuple[bytes, float] | None:
        """The next reply owed for ``buffer`` and when it is to be sent; None when there is no
        complete frame left. Frames that get no reply are consumed (and counted) on the way."""
        while buffer:
            n = rtu.request_length(buffer)
            if n is None or len(buffer) < n:
                if time.perf_counter() - arrival > _PARTIAL_FRAME_S:
                    self.counts["bad_frames"] += 1
                    buffer.clear()
                return None
            frame = bytes(buffer[:n])
            del buffer[:n]
            request = rtu.parse_request(frame)
            if request is None:  # bad CRC: a real device stays silent; resynchronise
                self.counts["bad_frames"] += 1
                buffer.clear()
                return None
            outgoing = self._serve(request, frame, arrival)
            if outgoing is not None:
                return outgoing
        return None

    def _serve(self, request: rtu.Request, frame: bytes,
               arrival: float) -> tuple[bytes, float] | None:
        """Carry out one request; its reply frame and send time, None for silence."""
        instrument = self.instruments.get(request.unit)
        request_end = max(arrival, self._line_free_at)
        if self.timing is not None:
            request_end += self.timing.frame_s(len(frame))
        if instrument is None:
            self.counts["ignored"] += 1
            self._line_free_at = request_end + self._gap_s()
            return None
        baud = self.bauds.get(request.unit)
        if baud is not None and self._master_baud() != baud:
            self.counts["wrong_baud"] += 1  # garbled at this rate: a real device stays silent
            self._line_free_at = request_end + self._gap_s()
            return None
        self.counts["requests"] += 1
        with self.world.lock:
            t = self.world.time_s
            instrument.update(self.world, t, self.faults)
            fault = self.faults.reply_fault(self._fault_name(request.unit, instrument), t)
            if fault is not None and fault.kind == "exception_response":
                reply = b""  # refused: the request is not carried out
            else:
                reply = self._answer(instrument, request, t)
        action = ReplyAction(reply)
        if fault is not None:
            self.counts["faulted"] += 1
            action = faulty_reply(fault, request, reply)
        if action.frame is None:
            self._line_free_at = request_end + self._gap_s()
            return None
        send_at = request_end + action.delay_s
        if self.timing is not None:
            send_at += self.timing.gap_s + self.timing.turnaround_s
            send_at += self.timing.frame_s(len(action.frame))
        self._line_free_at = send_at + self._gap_s()  # at the earliest; _send moves it on
        return action.frame, send_at

    def _answer(self, instrument: EmulatedInstrument, request: rtu.Request, t: float) -> bytes:
        try:
            if request.function in (rtu.READ_HOLDING, rtu.READ_INPUT):
                image = self._image(instrument, request, t)
                words = instrument.read(request.function, request.address, request.count, image)
                return rtu.read_reply(request.unit, request.function, words)
            if request.function in (rtu.READ_COILS, rtu.READ_DISCRETE):
                if not 1 <= request.count <= rtu.MAX_BIT_COUNT:
                    raise DeviceRefusal(rtu.ILLEGAL_VALUE)
                image = self._image(instrument, request, t)
                bits = instrument.read(request.function, request.address, request.count, image)
                return rtu.bits_reply(request.unit, request.function, bits)
            if request.function in (rtu.WRITE_REGISTER, rtu.WRITE_REGISTERS):
                instrument.write(self.world, request.address, request.values)
            elif request.function == rtu.WRITE_COIL:
                if request.values[0] not in (rtu.COIL_ON, rtu.COIL_OFF):
                    raise DeviceRefusal(rtu.ILLEGAL_VALUE)
                instrument.write_coil(self.world, request.address, request.values[0] != 0)
            else:
                raise DeviceRefusal(rtu.ILLEGAL_FUNCTION)
            return rtu.write_reply(request)
        except DeviceRefusal as refusal:
            return rtu.exception_reply(request.unit, request.function, refusal.code)

    def _fault_name(self, unit: int, instrument: EmulatedInstrument) -> str:
        """The device name the faults of ``unit`` on this line are looked up by."""
        return self.fault_names.get(unit, instrument.name)

    def _image(self, instrument: EmulatedInstrument, request: rtu.Request, t: float
               ) -> dict[int, int]:
        unit = request.unit
        if self.faults.active(self._fault_name(unit, instrument), "stuck_value", t) is None:
            self._frozen.pop(unit, None)
            return instrument.read_image(self.world, request.function, request.address,
                                         request.count)
        if unit not in self._frozen:
            self._frozen[unit] = instrument.image(self.world)
        return self._frozen[unit]

    def _master_baud(self) -> int | None:
        """The baud rate the master set on the pty (its termios output speed)."""
        try:
            speed = termios.tcgetattr(self._slave)[5]
        except (termios.error, OSError):
            return None
        return _SPEEDS.get(speed)

    def _gap_s(self) -> float:
        return self.timing.gap_s if self.timing is not None else 0.0

    def _send(self, frame: bytes, send_at: float, generation: int) -> None:
        """Write ``frame`` at ``send_at`` unless the line was unplugged (or stopped) meanwhile;
        the wait holds no lock."""
        if not self._wait_until(send_at):
            return
        with self._lock:
            if self._generation != generation or self._master < 0:
                return
            self._write_reply(frame, send_at)

    def _write_reply(self, frame: bytes, send_at: float) -> None:
        """Write ``frame`` (due at ``send_at``) to the master now; the line's lock is held."""
        written_at = time.perf_counter()
        with contextlib.suppress(OSError):
            os.write(self._master, frame)
            self.counts["replies"] += 1
        self._line_free_at = max(send_at, written_at) + self._gap_s()

    def _wait_until(self, deadline: float) -> bool:
        """Wait for ``deadline``; False if :meth:`stop` came first."""
        remaining = deadline - time.perf_counter()
        if remaining > 0.002 and self._stop.wait(remaining - 0.001):
            return False
        pause_until(deadline)
        return True
