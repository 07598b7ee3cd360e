"""The one Recorder every producer writes to; it fans out to its sinks.

The sinks are the MCAP file (``mcap_path``), the Rerun live view (``rerun``) and any others
given as ``sinks=[...]`` (``SinkThread`` subclasses). Each declares what it is: *durable* (the
run's record, as the file: backpressure, and its failure is a storage fault) or *best effort*
(as the live view: its failure is a warning, and the run goes on without it).

``write`` and ``event`` only append to in-memory buffers (cheap enough for a control loop).
Every ``flush_interval_s`` of bench time the buffers are sealed into one block and handed to
each sink's own thread, which writes it (the MCAP sink closes a chunk). A killed process loses at
most the unsealed interval, the queued blocks and the one being written.

On the virtual clock at most ``MAX_BACKLOG_BLOCKS`` blocks wait for a durable sink (a kill loses
at most 1 s of bench time) and the run waits for it. In real time its queue is sized in
seconds (``DURABLE_QUEUE_S`` of bench time: 8 blocks of 0.25 s, so a disk may stall that long);
when the writer is that far behind, the run waits at most ``REALTIME_SUBMIT_WAIT_S`` (the
tick is never held up), keeps the block in memory (written at ``finish``: nothing is dropped)
and reports a storage fault: the disk is too slow (``durable_queue_blocks`` sizes a queue).

A storage fault (``storage_fault``: that, a full file system, the file or its directory removed,
a failed write, a durable writer that did not finish) is, by default, raised as ``RunAborted`` from
the next ``write``/``finish`` (``raise_on_storage_fault``). The bench runner turns that off and
reads ``storage_fault`` every tick instead: its supervisor trips on it, and the safe sequence's
events still reach the file (``bench.recording.mcap_sink``). A best-effort sink (the live view)
has nothing to lose on a crash: in real time it is never waited for (an unbounded, merging
queue), and its failure never stops a run.
"""

from __future__ import annotations

import math
import threading
import time
import warnings
from collections.abc import Iterable
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

import numpy as np

from bench.errors import BenchError, ExitCode, RunAborted
from bench.recording.blocks import Block, Event, TopicBuffer, normalise_level
from bench.recording.durable_file import storage_fault_text
from bench.recording.mcap_sink import McapSink
from bench.recording.run_info import RUN_STATUSES, RunInfo
from bench.recording.schemas import TopicSchema, check_field_names
from bench.recording.sink_thread import SinkThread
from bench.recording.topics import EVENTS

if TYPE_CHECKING:
    import rerun as rr

    from bench.recording.rerun_sink import RerunSink

FLUSH_INTERVAL_S = 0.25
MAX_BACKLOG_BLOCKS = 2  # blocks waiting for the file (virtual clock), the live view (virtual only)
DURABLE_QUEUE_S = 2.0  # real time: bench time that may wait for the file (the disk is too slow)
REALTIME_SUBMIT_WAIT_S = 0.002  # a real-time loop waits at most this for room in the queue
CLOSE_TIMEOUT_S = 30.0
_END_LEVELS = {"success": "info", "fail": "warning", "abort": "error"}


class RecordingError(BenchError):
    """The recording file cannot be created (exit 3)."""

    exit_code = ExitCode.BAD_INPUT


class Recorder:
    """Records samples and events of one run; ``finish`` always writes the end status.

    ``mcap_path`` or ``rerun`` (a configured ``rerun.RecordingStream`` or a ``RerunSink``) may
    be ``None``. As a context manager it finishes with ``"abort"`` when the block raises and
    with ``"success"`` otherwise, unless ``finish`` was called already.
    """

    def __init__(
        self,
        mcap_path: str | Path | None = None,
        *,
        run: RunInfo,
        rerun: RerunSink | rr.RecordingStream | None = None,
        sinks: Iterable[SinkThread] = (),
        flush_interval_s: float = FLUSH_INTERVAL_S,
    ) -> None:
        if flush_interval_s <= 0:
            raise ValueError("flush_interval_s must be positive")
        self.run = run
        self.path = Path(mcap_path) if mcap_path is not None else None
        self.flush_interval_s = flush_interval_s
        virtual = run.clock == "virtual"
        self._file_wait_s = None if virtual else REALTIME_SUBMIT_WAIT_S
        self.file_queue_blocks = durable_queue_blocks(run.clock, flush_interval_s)
        self._overflow: dict[int, list[Block]] = {}  # per durable sink: blocks its full queue
        self._fault: str | None = None  # the first storage fault of a durable sink, one line
        self._fault_at = ""  # where it was: the sink's location
        self.raise_on_storage_fault = True
        self._lock = threading.RLock()
        self._buffers: dict[str, TopicBuffer] = {}
        self._fields: dict[str, frozenset[str]] = {}
        self._events: list[Event] = []
        self._t_last = 0.0
        self._next_flush_s = flush_interval_s
        self._finished = False
        self.samples = 0
        self.mcap: McapSink | None = None
        self.rerun: RerunSink | None = None
        self._durable: list[SinkThread] = []
        self._best_effort: list[SinkThread] = []
        if self.path is not None:
            try:
                self.mcap = McapSink(self.path, run, self.file_queue_blocks)
            except OSError as exc:
                why = storage_fault_text(exc, self.path)
                raise RecordingError(f"{self.path}: cannot create recording: {why}") from exc
            self._durable.append(self.mcap)
        if rerun is not None:
            from bench.recording.rerun_sink import RerunSink  # rerun only loads when used

            if not isinstance(rerun, RerunSink):
                backlog = MAX_BACKLOG_BLOCKS if virtual else None
                rerun = RerunSink(rerun, run.start_time_ns, backlog)
            rerun.start_time_ns = rerun.start_time_ns or run.start_time_ns
            self.rerun = rerun
            self._best_effort.append(rerun)
        for sink in sinks:
            (self._durable if sink.durable else self._best_effort).append(sink)
        for sink in self._sinks:
            sink.start()

    @property
    def _sinks(self) -> list[SinkThread]:
        return [*self._durable, *self._best_effort]

    @property
    def sinks(self) -> tuple[SinkThread, ...]:
        """Every sink still written to: the durable ones first, then the best-effort ones."""
        return tuple(self._sinks)

    @property
    def finished(self) -> bool:
        return self._finished

    @property
    def storage_fault(self) -> str | None:
        """The first storage fault of a durable sink, one line (``no space left on device``,
        ``the run directory is gone``, ``the disk holding ... is too slow: ...``), or None."""
        for sink in self._durable:
            if self._fault is not None:
                break
            if sink.fault is not None:
                self._fault, self._fault_at = sink.fault, sink.location
            elif sink.error is not None:
                self._fault_at = sink.location
                self._fault = (f"the {sink.label} writer failed: "
                               f"{storage_fault_text(sink.error, Path(sink.location))}")
        return self._fault

    @property
    def bench_time_s(self) -> float:
        """The latest bench time written so far."""
        return self._t_last

    def declare(self, topic: str, fields: tuple[str, ...], booleans: tuple[str, ...] = ()) -> None:
        """Fix a topic's fields before its first write, ``booleans`` among them recorded as
        booleans (a sample gives each as True/False, or None where it is not known; a column
        block as 1.0/0.0/NaN). Without it a topic's fields are all doubles."""
        with self._lock:
            if topic in self._buffers:
                raise ValueError(f"{topic}: declared after its first write")
            self._new_topic(topic, fields, frozenset(booleans))

    def write(self, topic: str, t_s: Any, **fields: Any) -> None:
        """Record one sample (scalar ``t_s`` and fields) or a column block (arrays, one per field).

        A topic's fields are fixed by its first write (or by :meth:`declare`); later writes
        must give the same names.
        """
        with self._lock:
            if self._finished:
                raise RuntimeError(f"{topic}: the recorder has finished")
            buffer = self._buffers.get(topic) or self._new_topic(topic, tuple(fields))
            if fields.keys() != self._fields[topic]:
                raise ValueError(
                    f"{topic}: fields {sorted(fields)} differ from the topic's "
                    f"{sorted(self._fields[topic])}"
                )
            names = buffer.schema.fields
            if isinstance(t_s, (float, int)) or np.ndim(t_s) == 0:  # a sample (ndim: slow)
                t_end = float(t_s)
                booleans = buffer.schema.booleans
                buffer.add_row((t_end, *[
                    math.nan if fields[name] is None and name in booleans else float(fields[name])
                    for name in names]))
                self.samples += 1
            else:
                t = np.asarray(t_s, dtype=np.float64).ravel()
                if t.size == 0:
                    return
                block = np.empty((t.size, len(names) + 1), dtype=np.float64)
                block[:, 0] = t
                for column, name in enumerate(names, start=1):
                    try:
                        block[:, column] = fields[name]
                    except ValueError as exc:
                        raise ValueError(f"{topic}.{name}: {exc}") from None
                buffer.add_block(block)
                self.samples += t.size
                t_end = float(t[-1])
            self._advance(t_end)

    def event(self, t_s: float, level: str, message: str, source: str = "bench") -> None:
        """Record an event on ``/bench/events`` (levels: debug, info, warning, error, fatal)."""
        with self._lock:
            if self._finished:
                raise RuntimeError("the recorder has finished")
            self._events.append(Event(float(t_s), normalise_level(level), str(message), source))
            self._advance(float(t_s))

    def flush(self) -> None:
        """Hand everything buffered to the sinks now (normally done every flush interval)."""
        with self._lock:
            self._submit()

    def finish(self, status: str, reason: str = "") -> None:
        """End the run: write the status (success, fail or abort) and close the sinks.

        Idempotent. Raises ``RunAborted`` if the MCAP file could not be written or its writer
        did not finish (with ``raise_on_storage_fault``; otherwise ``storage_fault`` says it).
        """
        if status not in RUN_STATUSES:
            raise ValueError(f"status {status!r} is not one of {', '.join(RUN_STATUSES)}")
        with self._lock:
            if self._finished:
                return
            text = f"run ended: {status}" + (f" ({reason})" if reason else "")
            self._events.append(Event(self._t_last, _END_LEVELS[status], text, "recorder"))  # type: ignore[arg-type]
            self._submit(final=True)
            self._finished = True
            for sink in self._sinks:
                if sink.close(status, reason, self._t_last, CLOSE_TIMEOUT_S):
                    continue
                if sink.durable:  # what it holds may be truncated: never a success
                    self._latch_fault(sink, f"the {sink.label} writer did not finish within "
                                      f"{CLOSE_TIMEOUT_S:g} s: {sink.location} may be incomplete")
                else:
                    warnings.warn(f"recorder: the {sink.name} sink did not finish in time",
                                  stacklevel=2)
            if self.mcap is not None and self.mcap.salvage_error is not None:
                warnings.warn(f"recorder: {self.path}: {self.mcap.salvage_error}", stacklevel=2)
            if self.raise_on_storage_fault:
                self._raise_if_file_failed()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc is None:
            self.finish("success")
            return
        try:
            self.finish("abort", f"{exc_type.__name__ if exc_type else 'error'}: {exc}")
        except RunAborted as secondary:
            warnings.warn(str(secondary), stacklevel=2)

    def _new_topic(self, topic: str, names: tuple[str, ...],
                   booleans: frozenset[str] = frozenset()) -> TopicBuffer:
        if topic == EVENTS:
            raise ValueError(f"{EVENTS} is written with Recorder.event, not write")
        if not topic.startswith("/"):
            raise ValueError(f"topic {topic!r} must start with '/'")
        check_field_names(topic, names)
        buffer = TopicBuffer(TopicSchema(topic, names, booleans))
        self._buffers[topic] = buffer
        self._fields[topic] = frozenset(names)
        return buffer

    def _advance(self, t_s: float) -> None:
        if t_s > self._t_last:
            self._t_last = t_s
        if self._t_last >= self._next_flush_s:
            self._submit()
            intervals = np.floor(self._t_last / self.flush_interval_s) + 1
            self._next_flush_s = float(intervals * self.flush_interval_s)

    def _submit(self, final: bool = False) -> None:
        samples = {}
        for topic, buffer in self._buffers.items():
            values = buffer.take()
            if values is not None:
                samples[topic] = (buffer.schema, values)
        events, self._events = tuple(self._events), []
        waiting = final and any(self._overflow.values())
        if not samples and not events and not waiting:
            return
        block = Block(samples, events, self._t_last)
        for sink in self._durable:
            self._submit_durable(sink, block, final)
        for sink in self._best_effort:
            sink.submit(block)
        if self.raise_on_storage_fault and not final:
            self._raise_if_file_failed()
        for sink in [s for s in self._best_effort if s.error is not None]:
            what = "live view" if sink is self.rerun else "sink"
            warnings.warn(f"{sink.name}: {what} stopped: {sink.error}", stacklevel=3)
            sink.close("abort", f"{sink.name} sink failed", self._t_last, 1.0)
            self._best_effort.remove(sink)
            if sink is self.rerun:
                self.rerun = None

    def _submit_durable(self, sink: SinkThread, block: Block, final: bool) -> None:
        """Hand ``block`` to a durable sink after the blocks waiting in memory, in order; in real
        time a full queue keeps them in memory (written at ``finish``) and is a storage fault."""
        pending = [*self._overflow.pop(id(sink), []), block]
        deadline = time.monotonic() + CLOSE_TIMEOUT_S  # the end waits this long in all
        for i, waiting in enumerate(pending):
            wait = max(0.0, deadline - time.monotonic()) if final else self._file_wait_s
            if not sink.submit(waiting, wait):
                self._overflow[id(sink)] = pending[i:]
                self._latch_fault(sink, sink.too_slow(DURABLE_QUEUE_S))
                return

    def _latch_fault(self, sink: SinkThread, text: str) -> None:
        """Keep ``text`` (of ``sink``) as the storage fault unless one was seen before."""
        if self.storage_fault is None:
            self._fault, self._fault_at = text, sink.location

    def _raise_if_file_failed(self) -> None:
        fault = self.storage_fault
        if fault is None or not self._durable:  # no fault, or raised already
            return
        failed, self._durable = self._durable, []
        self.mcap = None
        for sink in failed:
            sink.close("abort", f"recording: {fault}", self._t_last, CLOSE_TIMEOUT_S)
        raise RunAborted(f"{self._fault_at}: recording failed: {fault}")


def durable_queue_blocks(clock: str, flush_interval_s: float = FLUSH_INTERVAL_S) -> int:
    """How many blocks a durable sink's queue should hold: on the virtual clock few (the run
    waits for it, and what a kill loses stays small); in real time ``DURABLE_QUEUE_S`` of bench
    time, so a disk may stall that long before it is a storage fault."""
    if clock == "virtual":
        return MAX_BACKLOG_BLOCKS
    return max(MAX_BACKLOG_BLOCKS, math.ceil(DURABLE_QUEUE_S / flush_interval_s - 1e-9))
