"""Step an emulated bench to wall-clock time in its own thread.

Each cycle is one :meth:`sim.emulators.EmulatedBench.step` by the steps wall time asks for
(none: the emulators' turn only): every ``period_s`` (default 1 ms) while a master talks to
the bench, every ``idle_period_s`` (default 50 ms: batches, a sleeping thread) once no RS485
request and no CAN command has come for ``idle_after_s``. A request never waits for the next
batch: the lines call :meth:`RealTimeWorld.catch_up` before they take it, which steps the world
to the wall clock at once and wakes the thread into its short period. If the world falls more
than ``max_lag_s`` behind (the machine was busy), it skips ahead instead of racing to catch up,
and counts the overrun: ``overruns``, ``skipped_s`` (world time given up in all),
``max_lag_seen_s``, for the owner to report.
"""

from __future__ import annotations

import math
import threading
import time

from sim.emulators.bench_world import EmulatedBench
from sim.emulators.rs485_line import IDLE_POLL_S


class RealTimeWorld:
    """Runs ``bench`` at wall-clock speed until :meth:`stop`."""

    def __init__(
        self,
        bench: EmulatedBench,
        *,
        period_s: float = 0.001,
        max_lag_s: float = 0.25,
        idle_period_s: float = 0.05,
        idle_after_s: float = 1.0,
    ) -> None:
        self.bench = bench
        self.world = bench.world
        self.period_s = period_s
        self.max_lag_s = max_lag_s
        self.idle_period_s = max(idle_period_s, period_s)
        self.idle_after_s = idle_after_s
        self.idle = False  # stepping in batches (no master heard for idle_after_s)
        self.overruns = 0
        self.skipped_s = 0.0
        self.max_lag_seen_s = 0.0
        self._stop = threading.Event()
        self._wake = threading.Event()  # a request came: out of the batches at once
        self._step_lock = threading.Lock()  # one stepper at a time: the thread or catch_up
        self._anchor = (time.perf_counter(), self.world.step_count)
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None

    def start(self) -> RealTimeWorld:
        self._stop.clear()
        self._anchor = (time.perf_counter(), self.world.step_count)
        for line in self.bench.lines:  # the steps update the lines: their threads may sleep
            line.before_requests = self.catch_up
            line.idle_poll_s = max(line.idle_poll_s, self.idle_period_s)
        self._thread = threading.Thread(target=self._run, name="world-realtime", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        for line in self.bench.lines:
            line.before_requests = None
            line.idle_poll_s = IDLE_POLL_S

    def catch_up(self) -> None:
        """Step the world to the wall clock now (a line is about to take a request) and leave
        the batches; called from the lines' threads."""
        if self.idle and self.running:
            self._wake.set()
            self._step_to_wall_clock()

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def __enter__(self) -> RealTimeWorld:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        try:
            self._loop()
        except BaseException as exc:  # reported by the owner (bench sim serve) and re-raised
            self.error = exc

    def _step_to_wall_clock(self) -> None:
        """One step by the steps wall time asks for; an overrun skips ahead instead."""
        world = self.world
        with self._step_lock:
            now = time.perf_counter()
            anchor_wall, anchor_step = self._anchor
            lag_steps = anchor_step + world.steps_for(now - anchor_wall) - world.step_count
            lag_s = lag_steps * world.dt_s
            self.max_lag_seen_s = max(self.max_lag_seen_s, lag_s)
            if lag_s > self.max_lag_s:
                self.overruns += 1
                self.skipped_s += lag_s
                self._anchor = (now, world.step_count)
                lag_steps = 0
            self.bench.step(lag_steps)

    def _heard(self) -> int:
        """Requests and commands heard so far (any change: a master is there)."""
        drive = self.bench.drive
        heard = drive.counts["commands"] if drive is not None else 0
        return heard + sum(line.counts["requests"] for line in self.bench.lines)

    def _loop(self) -> None:
        heard, heard_at = self._heard(), -math.inf  # idle until a master is heard
        next_cycle = time.perf_counter()
        while not self._stop.is_set():
            self._step_to_wall_clock()
            now = time.perf_counter()
            if (count := self._heard()) != heard or self._wake.is_set():
                heard, heard_at = count, now
                self._wake.clear()
            self.idle = now - heard_at > self.idle_after_s
            next_cycle += self.idle_period_s if self.idle else self.period_s
            wait = next_cycle - time.perf_counter()
            if wait > 0:
                (self._wake if self.idle else self._stop).wait(wait)
            else:
                next_cycle = time.perf_counter()
