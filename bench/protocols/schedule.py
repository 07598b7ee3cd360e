"""Protocol schedules on the integer tick grid: load-torque reference, speed reference, events.

Time in a run is an integer tick count (DESIGN.md §3): every protocol time is converted once to
the nearest tick (``ticks_at``), so a 1.5 s step at 100 Hz is tick 150 exactly, never a float
that lands inside a tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from bench.config.sections import ProtocolSection


def ticks_at(seconds: float, tick_hz: float) -> int:
    """The tick nearest to ``seconds`` on a ``tick_hz`` grid."""
    return round(seconds * tick_hz)


@dataclass(frozen=True)
class Segment:
    """The load reference over ticks ``[start_tick, end_tick)``: linear from start to end value."""

    start_tick: int
    end_tick: int
    start_nm: float
    end_nm: float

    def value_at(self, tick: int) -> float:
        if self.end_tick <= self.start_tick + 1 or self.start_nm == self.end_nm:
            return self.start_nm
        fraction = (tick - self.start_tick) / (self.end_tick - self.start_tick)
        return self.start_nm + fraction * (self.end_nm - self.start_nm)


@dataclass(frozen=True)
class ScheduledEvent:
    """A protocol event (load step, new level...) that the runner records at its tick."""

    tick: int
    message: str


@dataclass(frozen=True)
class Schedule:
    """What a protocol asks of the bench at every tick ``0 <= tick < duration_ticks``.

    The speed reference is held from tick 0; the load reference is 0 outside the segments. With
    ``current_segments`` the segments are the brake current in A, commanded open loop (the host
    torque PI bypassed: ``brake-map``); from ``drive_off_tick`` on the drive is commanded
    disabled and the shaft coasts (``coast-down``).
    """

    tick_hz: float
    duration_ticks: int
    speed_reference_rad_s: float
    segments: tuple[Segment, ...]
    events: tuple[ScheduledEvent, ...] = ()
    current_segments: bool = False
    drive_off_tick: int | None = None

    def drive_enabled(self, tick: int) -> bool:
        """Whether the drive is commanded enabled at ``tick``."""
        return self.drive_off_tick is None or tick < self.drive_off_tick

    @property
    def period_s(self) -> float:
        return 1.0 / self.tick_hz

    @property
    def duration_s(self) -> float:
        return self.duration_ticks / self.tick_hz

    def time_of(self, tick: int) -> float:
        """Bench time of a tick, computed from the integer count (never accumulated)."""
        return tick / self.tick_hz

    def load_reference_nm(self, tick: int) -> float:
        """The load-torque reference at ``tick`` (Nm)."""
        for segment in self.segments:
            if segment.start_tick <= tick < segment.end_tick:
                return segment.value_at(tick)
        return 0.0

    def load_references_nm(self) -> npt.NDArray[np.float64]:
        """The load reference at every tick of the run."""
        return np.array([self.load_reference_nm(k) for k in range(self.duration_ticks)])

    def peak_load_nm(self) -> float:
        """The largest load reference anywhere in the schedule (0 for a current schedule)."""
        values = [max(s.start_nm, s.end_nm) for s in self.segments if not self.current_segments]
        return max(values, default=0.0)

    def events_at(self, tick: int) -> tuple[ScheduledEvent, ...]:
        return tuple(e for e in self.events if e.tick == tick)


def ramp_then_hold(
    settings: ProtocolSection, tick_hz: float, ramp_message: str, held_message: str
) -> Schedule:
    """The load rises from 0 at ``step_time_s`` to ``load_torque_nm`` at ``ramp_rate_nm_s`` (at
    least one tick) and is held to ``duration_s``; ``ramp_message`` is the event at the start of
    the ramp, ``held_message`` the one at its top (``ramp`` and ``hold`` protocols)."""
    duration = ticks_at(settings.duration_s, tick_hz)
    start = ticks_at(settings.step_time_s, tick_hz)
    load = settings.load_torque_nm
    ramp_ticks = max(1, math.ceil(load / settings.ramp_rate_nm_s * tick_hz))
    top = min(start + ramp_ticks, duration)
    segments = (Segment(start, top, 0.0, load), Segment(top, duration, load, load))
    events = (ScheduledEvent(start, ramp_message), ScheduledEvent(top, held_message))
    return Schedule(tick_hz, duration, settings.speed_reference_rad_s, segments, events)
