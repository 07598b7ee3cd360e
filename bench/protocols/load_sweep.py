"""``load-sweep``: several load levels one after another; ripple against load (conclusion 1)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.analysis.statistics import mean, peak_to_peak, ripple_pct
from bench.config.sections import ProtocolSection
from bench.protocols.base import BenchProtocol
from bench.protocols.checks import CheckResult, at_least, within_pct
from bench.protocols.schedule import Schedule, ScheduledEvent, Segment, ticks_at
from bench.protocols.trace import Trace


@dataclass(frozen=True)
class LoadSweep(BenchProtocol):
    """Each of ``load_levels_nm`` is held ``level_duration_s`` from ``step_time_s`` on; the run
    lasts ``step_time_s + levels x level_duration_s`` (``duration_s`` is not used).

    Statistics of a level over [level start + ``settle_s``, level end). Acceptance: every
    level's torque and speed means within tolerance, and the torque ripple (peak-to-peak, Nm)
    rising with load: a least-squares slope of ripple against load > 0 (the paper's conclusion 1).
    """

    NAME = "load-sweep"  # bench run NAME
    SUMMARY = "load levels one after another, ripple against load"

    @classmethod
    def build(cls, settings: ProtocolSection, tick_hz: float) -> LoadSweep:
        step = ticks_at(settings.step_time_s, tick_hz)
        per_level = ticks_at(settings.level_duration_s, tick_hz)
        segments = []
        events = []
        for i, level in enumerate(settings.load_levels_nm):
            start = step + i * per_level
            segments.append(Segment(start, start + per_level, level, level))
            events.append(ScheduledEvent(start, f"load level {i + 1}: {level:g} Nm"))
        duration = step + len(segments) * per_level
        schedule = Schedule(tick_hz, duration, settings.speed_reference_rad_s, tuple(segments),
                            tuple(events))
        return cls(cls.NAME, settings, schedule)

    def levels(self, trace: Trace) -> list[dict[str, float]]:
        """Per level: load, torque and speed means, torque ripple (Nm and %), speed ripple (%)."""
        rows = []
        settle = self.settings.settle_s
        for segment in self.schedule.segments:
            start = self.schedule.time_of(segment.start_tick) + settle
            end = self.schedule.time_of(segment.end_tick)
            rows_in = trace.window(start, end)
            torque = trace.torque_nm[rows_in]
            speed = trace.speed_rad_s[rows_in]
            rows.append({
                "load_nm": segment.start_nm,
                "torque_mean_nm": mean(torque),
                "speed_mean_rad_s": mean(speed),
                "torque_ripple_nm": peak_to_peak(torque),
                "torque_ripple_pct": ripple_pct(torque),
                "speed_ripple_pct": ripple_pct(speed),
            })
        return rows

    def metrics(self, trace: Trace) -> dict[str, Any]:
        rows = self.levels(trace)
        return {"levels": rows, "ripple_slope_nm_per_nm": _ripple_slope(rows)}

    def acceptance(self, trace: Trace) -> list[CheckResult]:
        s = self.settings
        metrics = self.metrics(trace)
        results = []
        for row in metrics["levels"]:
            load = row["load_nm"]
            results.append(within_pct(f"level_{load:g}nm_torque_mean", row["torque_mean_nm"], load,
                                      s.torque_tolerance_pct, "Nm"))
            results.append(within_pct(f"level_{load:g}nm_speed_mean", row["speed_mean_rad_s"],
                                      s.speed_reference_rad_s, s.speed_tolerance_pct, "rad/s"))
        if len(metrics["levels"]) >= 2:
            results.append(at_least("torque_ripple_rises_with_load",
                                    metrics["ripple_slope_nm_per_nm"], 0.0, "Nm/Nm",
                                    "least-squares slope of torque ripple (p-p) against load"))
        return results


def _ripple_slope(rows: list[dict[str, float]]) -> float:
    loads = np.array([r["load_nm"] for r in rows])
    ripple = np.array([r["torque_ripple_nm"] for r in rows])
    if loads.size < 2 or np.ptp(loads) == 0.0 or not np.all(np.isfinite(ripple)):
        return float("nan")
    return float(np.polyfit(loads, ripple, 1)[0])
