"""``coast-down``: up to speed unloaded, then the drive disabled and the shaft left to coast.

The brake stays released (0 A) the whole run, so its hysteresis leaves no residual torque; from
``step_time_s`` the drive is commanded disabled and only the shaft's own friction (viscous and
Coulomb) slows the train: the recording ``bench fit`` takes the inertia and friction from.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.analysis.statistics import mean
from bench.config.sections import ProtocolSection
from bench.protocols.base import BenchProtocol
from bench.protocols.checks import CheckResult, at_most, within_pct
from bench.protocols.schedule import Schedule, ScheduledEvent, ticks_at
from bench.protocols.trace import Trace

STOPPED_FRACTION = 0.05  # "coasted down": below 5 % of the reference by the end


@dataclass(frozen=True)
class CoastDown(BenchProtocol):
    """Acceptance: the speed before the release within ``speed_tolerance_pct`` of the reference
    (over [release - ``settle_s``, release)); at the end, below 5 % of it (the drive let go)."""

    NAME = "coast-down"  # bench run NAME
    SUMMARY = "up to speed unloaded, then the drive disabled: the shaft coasts to rest"

    @classmethod
    def build(cls, settings: ProtocolSection, tick_hz: float) -> CoastDown:
        duration = ticks_at(settings.duration_s, tick_hz)
        release = ticks_at(settings.step_time_s, tick_hz)
        events = (ScheduledEvent(release, "coast-down: drive disabled, brake released"),)
        schedule = Schedule(tick_hz, duration, settings.speed_reference_rad_s, (), events,
                            drive_off_tick=release)
        return cls(cls.NAME, settings, schedule)

    @property
    def step_tick(self) -> int:
        off = self.schedule.drive_off_tick
        return 0 if off is None else off

    def metrics(self, trace: Trace) -> dict[str, Any]:
        release = self.step_time_s
        before = trace.window(release - self.settings.settle_s, release)
        after = trace.window(release)
        speed = trace.speed_rad_s
        start = mean(speed[before])
        below = np.flatnonzero(after & (speed <= STOPPED_FRACTION * start))
        stop_s = float(trace.t_s[below[0]]) if below.size else float("nan")
        return {
            "release_s": release,
            "speed_before_rad_s": start,
            "torque_before_nm": mean(trace.torque_nm[before]),
            "stopped_s": stop_s,
            "coast_s": stop_s - release,
            "speed_end_rad_s": float(speed[after][-1]) if after.any() else float("nan"),
        }

    def acceptance(self, trace: Trace) -> list[CheckResult]:
        s = self.settings
        m = self.metrics(trace)
        return [
            within_pct("speed_before_release", m["speed_before_rad_s"], s.speed_reference_rad_s,
                       s.speed_tolerance_pct, "rad/s", "mean over [release - settle_s, release)"),
            at_most("speed_at_end", m["speed_end_rad_s"],
                    STOPPED_FRACTION * s.speed_reference_rad_s, "rad/s",
                    "the shaft coasted down once the drive was disabled"),
        ]
