"""Bench clocks: virtual (bench time is the tick count) and real time (wall-clock deadlines).

The runner calls the same two methods on either clock, so one loop serves both:
``start()`` once, then ``wait_for(tick)`` before each tick, which returns that tick's lateness
(how long after its deadline it started, in seconds). ``elapsed_s()`` is the clock's own time
since start: the tick count on the virtual clock, the wall clock in real time.
"""

from __future__ import annotations

import contextlib
import os
import time
from typing import Literal, Protocol

ClockKind = Literal["virtual", "realtime"]

# The scheduling priority (nice value) of a real-time run and of the served bench, where the
# process may take it (root, or CAP_SYS_NICE / an RLIMIT_NICE that allows it): a bench PC's
# control loop and its instruments come before whatever else the machine runs. Measured on the
# 2-core VM with two CPU-bound processes beside: the hardware backend against `bench sim serve`
# at the shipped limits tripped "host stall" (ticks 0.105-0.112 s late) in 5 runs of 9 of its
# five tests at nice 0 (1-3 tests each), and in none of 3 with the tests' processes at nice -10.
# It does nothing for the hypervisor's own stalls (steal time).
REALTIME_NICE = -10


class Clock(Protocol):
    """What the run loop needs of a clock."""

    kind: ClockKind
    period_s: float

    def start(self) -> None: ...

    def wait_for(self, tick: int) -> float: ...

    def elapsed_s(self) -> float: ...


class VirtualClock:
    """Bench time = tick x period; never waits, so a run goes as fast as the loop allows and is
    deterministic for a seed. The simulated world is advanced by the backend, one period a tick."""

    kind: ClockKind = "virtual"

    def __init__(self, tick_hz: float) -> None:
        self.period_s = 1.0 / tick_hz
        self._tick = 0

    def start(self) -> None:
        self._tick = 0

    def wait_for(self, tick: int) -> float:
        self._tick = tick
        return 0.0

    def elapsed_s(self) -> float:
        return self._tick * self.period_s


class RealTimeClock:
    """Deadline scheduling on the monotonic clock: tick ``k`` is due at ``start + k x period``.

    Deadlines never drift: a late tick does not move later deadlines, and a tick already overdue
    runs at once (its lateness says by how much). Sleeping stops ``spin_s`` before the deadline
    and the rest is a short busy wait, which keeps lateness well under a millisecond on Linux.
    """

    kind: ClockKind = "realtime"

    def __init__(self, tick_hz: float, spin_s: float = 0.0002) -> None:
        self.period_s = 1.0 / tick_hz
        self._period_ns = round(1e9 / tick_hz)
        self._spin_ns = round(spin_s * 1e9)
        self._start_ns = time.monotonic_ns()

    def start(self) -> None:
        self._start_ns = time.monotonic_ns()

    def deadline_ns(self, tick: int) -> int:
        return self._start_ns + tick * self._period_ns

    def wait_for(self, tick: int) -> float:
        deadline = self.deadline_ns(tick)
        remaining = deadline - time.monotonic_ns()
        if remaining > self._spin_ns:
            time.sleep((remaining - self._spin_ns) / 1e9)
        while (now := time.monotonic_ns()) < deadline:
            pass
        return (now - deadline) / 1e9

    def elapsed_s(self) -> float:
        return (time.monotonic_ns() - self._start_ns) / 1e9


def raise_priority(nice: int = REALTIME_NICE) -> str:
    """Give the calling thread, and the threads and processes it starts from now on (a Linux
    thread's nice value is its own, inherited by what it starts), the nice value ``nice`` unless
    it has a higher priority already. Returns, for the run's record, the priority it runs at
    (``"at nice -10 (raised from 0)"``) and, when it could not be raised, why."""
    if not hasattr(os, "setpriority"):
        return "at the normal priority (this system has no setpriority)"
    current = os.getpriority(os.PRIO_PROCESS, 0)
    if current <= nice:
        return f"at nice {current}"
    try:
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    except OSError as exc:
        return (f"at nice {current} (raising it to {nice} needs root or CAP_SYS_NICE: "
                f"{exc.strerror})")
    return f"at nice {nice} (raised from {current})"


def current_nice() -> int | None:
    """The calling thread's nice value (None where the system has none)."""
    return os.getpriority(os.PRIO_PROCESS, 0) if hasattr(os, "getpriority") else None


def restore_priority(nice: int | None) -> None:
    """Give the calling thread its nice value ``nice`` back after a run (lowering a priority
    needs no permission): an in-process caller, a test or a study, keeps its own."""
    if nice is not None and current_nice() != nice:
        with contextlib.suppress(OSError):
            os.setpriority(os.PRIO_PROCESS, 0, nice)


def make_clock(kind: ClockKind, tick_hz: float) -> VirtualClock | RealTimeClock:
    """The clock of a run: ``virtual`` or ``realtime``."""
    return RealTimeClock(tick_hz) if kind == "realtime" else VirtualClock(tick_hz)
