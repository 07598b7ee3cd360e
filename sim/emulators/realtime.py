"""Step an emulated bench to wall-clock time in its own thread.

Each cycle is one :meth:`sim.emulators.EmulatedBench.step` by the steps wall time asks for
(none: the emulators' turn only). While a master talks to the bench the world steps at least
every ``period_s``: by default the drive's shortest frame period (10 ms, so its frames leave at
their own rate; 1 ms without a drive); the thread steps only when no request's catch-up did
within the period. A CAN command is taken at the next step (the host's speed
reference and enable change a few times a run; its load goes over RS485). Once no RS485 request
and no CAN command has come for ``idle_after_s`` it steps every ``idle_period_s`` (default
50 ms: batches, a sleeping thread). A request never waits for a step: the lines call
:meth:`RealTimeWorld.catch_up` before they take one, which steps the world to the wall clock at
once unless it stepped within ``fresh_s`` (1 ms), and wakes the thread out of the batches. If
the world falls more than ``max_lag_s`` behind (the machine was busy), it skips ahead instead
of racing to catch up, and counts the overrun: ``overruns``, ``skipped_s`` (world time given up
in all), ``max_lag_seen_s``, for the owner to report.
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
        period_s: float | None = None,
        fresh_s: float = 0.001,
        max_lag_s: float = 0.25,
        idle_period_s: float = 0.05,
        idle_after_s: float = 1.0,
    ) -> None:
        self.bench = bench
        self.world = bench.world
        self.period_s = period_s if period_s is not None else _frame_period_s(bench)
        self.fresh_s = fresh_s  # a request within this of the last step takes the world as is
        self.max_lag_s = max_lag_s
        self.idle_period_s = max(idle_period_s, self.period_s)
        self.idle_after_s = idle_after_s
        self.idle = False  # stepping in batches (no master heard for idle_after_s)
        self.overruns = 0
        self.skipped_s = 0.0
        self.max_lag_seen_s = 0.0
        self._stop = threading.Event()
        self._wake = threading.Event()  # a request came: out of the batches at once
        self._step_lock = threading.Lock()  # one stepper at a time: the thread or catch_up
        self._anchor = (time.perf_counter(), self.world.step_count)
        self._stepped_at = -math.inf  # wall time of the last step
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
        """Step the world to the wall clock now (a line is about to take a request: it answers
        from the world of this moment, not of the last step) and leave the batches; called
        from the lines' threads."""
        if not self.running:
            return
        if self.idle:
            self._wake.set()
        elif time.perf_counter() - self._stepped_at < self.fresh_s:
            return  # stepped within the last millisecond
        self._step_to_wall_clock(wait=False)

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

    def _step_to_wall_clock(self, *, wait: bool = True) -> None:
        """One step by the steps wall time asks for; an overrun skips ahead instead. Not
        ``wait``: nothing when the other stepper is at it (a request never queues behind the
        world's thread, which a busy host may have descheduled mid-step)."""
        if not self._step_lock.acquire(blocking=wait):
            return
        try:
            self._step_locked()
        finally:
            self._step_lock.release()

    def _step_locked(self) -> None:
        world = self.world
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
        self._stepped_at = now

    def _heard(self) -> int:
        """Requests and commands heard so far (any change: a master is there)."""
        drive = self.bench.drive
        heard = drive.counts["commands"] if drive is not None else 0
        return heard + sum(line.counts["requests"] for line in self.bench.lines)

    def _loop(self) -> None:
        heard, heard_at = self._heard(), -math.inf  # idle until a master is heard
        while not self._stop.is_set():
            period = self.idle_period_s if self.idle else self.period_s
            if time.perf_counter() - self._stepped_at >= period:
                self._step_to_wall_clock()  # none within the period (a request's catch-up is one)
            now = time.perf_counter()
            if (count := self._heard()) != heard or self._wake.is_set():
                heard, heard_at = count, now
                self._wake.clear()
            self.idle = now - heard_at > self.idle_after_s
            # the next step a period after the last one, this thread's or a request's catch-up
            # (the cycle never runs ahead of the clock, and never steps twice in a period)
            period = self.idle_period_s if self.idle else self.period_s
            wait = self._stepped_at + period - time.perf_counter()
            if wait > 0:
                (self._wake if self.idle else self._stop).wait(wait)


def _frame_period_s(bench: EmulatedBench) -> float:
    """The drive's shortest frame period (a step per frame), or 1 ms without a drive."""
    periods = bench.drive.periods_s.values() if bench.drive is not None else ()
    return min(periods) if periods else 0.001
