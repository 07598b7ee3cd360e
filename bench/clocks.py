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
from typing import Literal, NamedTuple, Protocol

ClockKind = Literal["virtual", "realtime"]

# The scheduling priority (nice value) of a real-time run and of the served bench, where the
# process may take it (root, or CAP_SYS_NICE / an RLIMIT_NICE that allows it): a bench PC's
# control loop and its instruments come before whatever else the machine runs. Measured on the
# 2-core VM with two CPU-bound processes beside: the hardware backend against `bench sim serve`
# at the shipped limits tripped "host stall" (ticks 0.105-0.112 s late) in 5 runs of 9 of its
# five tests at nice 0 (1-3 tests each), and in none of 3 with the tests' processes at nice -10.
# It does nothing for the hypervisor's own stalls (steal time).
REALTIME_NICE = -10
# The real-time policy as well, where the process may (root, CAP_SYS_NICE or RLIMIT_RTPRIO): a
# SCHED_FIFO thread runs before every normal one the moment it wakes; a nice value only weighs
# its share. Priority 10 of 1-99: above every normal thread, below the kernel's own real-time
# ones; the kernel keeps 5 % of each second for normal threads (sched_rt_runtime_us) whatever
# a real-time one does. Measured on the 2-core VM with two CPU-bound processes beside, the
# simulated bench's real-time run (it and its served child): tick lateness p99 3.0 and 5.1 ms
# at nice -10, 0.47 ms twice at SCHED_FIFO 10.
REALTIME_FIFO = 10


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


class SavedPriority(NamedTuple):
    """A thread's scheduling as it was before a run raised it (None: the system has none)."""

    nice: int | None
    policy: int | None
    rt_priority: int


def current_priority() -> SavedPriority:
    """The calling thread's nice value and scheduling policy, for :func:`restore_priority`."""
    nice = os.getpriority(os.PRIO_PROCESS, 0) if hasattr(os, "getpriority") else None
    if not hasattr(os, "sched_getscheduler"):
        return SavedPriority(nice, None, 0)
    return SavedPriority(nice, os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)


def raise_priority(nice: int = REALTIME_NICE, fifo: int = REALTIME_FIFO) -> str:
    """Give the calling thread, and the threads and processes it starts from now on (a Linux
    thread's scheduling is its own, inherited by what it starts), the nice value ``nice`` and
    the real-time policy SCHED_FIFO at priority ``fifo``, unless it has them already. Returns,
    for the run's record, what it runs at (``"at nice -10 (raised from 0) and SCHED_FIFO
    priority 10"``) and, for what it could not take, why."""
    return f"{_raise_nice(nice)}{_raise_fifo(fifo)}"


def _raise_nice(nice: int) -> str:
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


def _raise_fifo(priority: int) -> str:
    if not hasattr(os, "sched_setscheduler"):
        return "; no SCHED_FIFO on this system"
    policy, current = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    if policy == os.SCHED_FIFO and current >= priority:
        return f" and SCHED_FIFO priority {current}"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        return (f"; not SCHED_FIFO (priority {priority} needs root, CAP_SYS_NICE or an "
                f"RLIMIT_RTPRIO that allows it: {exc.strerror})")
    return f" and SCHED_FIFO priority {priority}"


def restore_priority(saved: SavedPriority) -> None:
    """Give the calling thread its scheduling ``saved`` back after a run (lowering a priority
    needs no permission): an in-process caller, a test or a study, keeps its own."""
    now = current_priority()
    if saved.policy is not None and (now.policy, now.rt_priority) != saved[1:]:
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, saved.policy, os.sched_param(saved.rt_priority))
    if saved.nice is not None and now.nice != saved.nice:
        with contextlib.suppress(OSError):
            os.setpriority(os.PRIO_PROCESS, 0, saved.nice)


def make_clock(kind: ClockKind, tick_hz: float) -> VirtualClock | RealTimeClock:
    """The clock of a run: ``virtual`` or ``realtime``."""
    return RealTimeClock(tick_hz) if kind == "realtime" else VirtualClock(tick_hz)
