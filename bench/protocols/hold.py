"""``hold``: a steady load held for the whole run (endurance, thermal drift of the brake)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.analysis.statistics import mean
from bench.config.sections import ProtocolSection
from bench.protocols.base import BenchProtocol
from bench.protocols.checks import CheckResult, at_most, within_pct
from bench.protocols.schedule import ramp_then_hold
from bench.protocols.trace import Trace


@dataclass(frozen=True)
class Hold(BenchProtocol):
    """The load is brought up at ``ramp_rate_nm_s`` from ``step_time_s`` and held to the end.

    Statistics over [load reached + ``settle_s``, end], split into two halves. Acceptance:
    torque and speed means within tolerance, and torque drift (second-half mean minus first-half
    mean) at most ``torque_tolerance_pct`` of the load in magnitude.
    """

    NAME = "hold"  # bench run NAME
    SUMMARY = "a steady load held for a long run"

    @classmethod
    def build(cls, settings: ProtocolSection, tick_hz: float) -> Hold:
        load = settings.load_torque_nm
        schedule = ramp_then_hold(settings, tick_hz, f"load up to {load:g} Nm",
                                  f"holding {load:g} Nm")
        return cls(cls.NAME, settings, schedule)

    def metrics(self, trace: Trace) -> dict[str, Any]:
        reached = self.schedule.time_of(self.schedule.segments[0].end_tick) + self.settings.settle_s
        end = self.schedule.duration_s
        middle = reached + (end - reached) / 2.0
        held = trace.window(reached)
        first, second = trace.window(reached, middle), trace.window(middle)
        temperature = trace.brake_temperature_c[np.isfinite(trace.brake_temperature_c)]
        return {
            "held_from_s": reached,
            "torque_mean_nm": mean(trace.torque_nm[held]),
            "speed_mean_rad_s": mean(trace.speed_rad_s[held]),
            "torque_drift_nm": mean(trace.torque_nm[second]) - mean(trace.torque_nm[first]),
            "brake_temperature_max_c": float(temperature.max()) if temperature.size else math.nan,
        }

    def acceptance(self, trace: Trace) -> list[CheckResult]:
        s = self.settings
        metrics = self.metrics(trace)
        drift_limit = abs(s.load_torque_nm) * s.torque_tolerance_pct / 100.0
        return [
            within_pct("held_torque_mean", metrics["torque_mean_nm"], s.load_torque_nm,
                       s.torque_tolerance_pct, "Nm"),
            within_pct("held_speed_mean", metrics["speed_mean_rad_s"], s.speed_reference_rad_s,
                       s.speed_tolerance_pct, "rad/s"),
            at_most("torque_drift", abs(metrics["torque_drift_nm"]), drift_limit, "Nm",
                    "|second-half mean - first-half mean| of the held torque"),
        ]
