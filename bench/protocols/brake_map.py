"""``brake-map``: the brake current ramped slowly up and down at constant speed.

From ``step_time_s`` the brake current (open loop, the host torque PI bypassed) rises at
``current_ramp_a_s`` to ``brake_current_max_a`` and falls back to 0 at the same rate, then once
more at twice the rate, while the drive holds ``speed_reference_rad_s``: the current-to-torque
map of the brake with its hysteresis (rising below falling), which ``bench fit`` identifies. The
second, faster cycle separates the hysteresis (the same at any rate) from a delay between the
current reading and the torque (a band that grows with the rate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from bench.analysis.statistics import mean
from bench.config.sections import ProtocolSection
from bench.protocols.base import BenchProtocol
from bench.protocols.checks import CheckResult, at_least, within_pct
from bench.protocols.schedule import Schedule, ScheduledEvent, Segment, ticks_at
from bench.protocols.trace import Trace


@dataclass(frozen=True)
class BrakeMap(BenchProtocol):
    """Acceptance: the speed mean over the ramps within ``speed_tolerance_pct`` of the reference
    (constant speed), and a torque at the top of the ramp (the brake took the current)."""

    NAME = "brake-map"  # bench run NAME
    SUMMARY = "the brake current ramped up and down at constant speed (its map)"

    @classmethod
    def build(cls, settings: ProtocolSection, tick_hz: float) -> BrakeMap:
        duration = ticks_at(settings.duration_s, tick_hz)
        start = ticks_at(settings.step_time_s, tick_hz)
        peak = settings.brake_current_max_a
        ramp = max(1, math.ceil(peak / settings.current_ramp_a_s * tick_hz))
        fast = max(1, math.ceil(ramp / 2))
        ticks = [start, start + ramp, start + 2 * ramp, start + 2 * ramp + fast,
                 start + 2 * ramp + 2 * fast]
        top, end, top2, end2 = (min(k, duration) for k in ticks[1:])
        segments = (Segment(start, top, 0.0, peak), Segment(top, end, peak, 0.0),
                    Segment(end, top2, 0.0, peak), Segment(top2, end2, peak, 0.0))
        rate = settings.current_ramp_a_s
        events = (ScheduledEvent(start, f"brake current ramp up to {peak:g} A at {rate:g} A/s"),
                  ScheduledEvent(top, f"brake current ramp down from {peak:g} A"),
                  ScheduledEvent(end, f"brake current ramp up to {peak:g} A at {2 * rate:g} A/s"),
                  ScheduledEvent(top2, f"brake current ramp down from {peak:g} A"))
        schedule = Schedule(tick_hz, duration, settings.speed_reference_rad_s, segments, events,
                            current_segments=True)
        return cls(cls.NAME, settings, schedule)

    @property
    def top_s(self) -> float:
        return self.schedule.time_of(self.schedule.segments[0].end_tick)

    @property
    def end_s(self) -> float:
        return self.schedule.time_of(self.schedule.segments[-1].end_tick)

    def metrics(self, trace: Trace) -> dict[str, Any]:
        on = trace.window(self.step_time_s, self.end_s)
        near_top = trace.window(self.top_s - 0.1, self.top_s + 0.1)
        return {
            "ramp_start_s": self.step_time_s,
            "ramp_top_s": self.top_s,
            "ramp_end_s": self.end_s,
            "speed_mean_rad_s": mean(trace.speed_rad_s[on]),
            "torque_top_nm": mean(trace.torque_nm[near_top]),
        }

    def acceptance(self, trace: Trace) -> list[CheckResult]:
        s = self.settings
        m = self.metrics(trace)
        return [
            within_pct("speed_on_ramps", m["speed_mean_rad_s"], s.speed_reference_rad_s,
                       s.speed_tolerance_pct, "rad/s", "mean over the current ramps"),
            at_least("torque_at_top", m["torque_top_nm"], 1.0, "Nm",
                     "sensor torque at the top of the current ramp"),
        ]
