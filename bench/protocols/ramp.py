"""``ramp``: the load rises linearly from 0 at ``step_time_s`` to ``load_torque_nm``, then holds."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from bench.analysis.statistics import mean, rms
from bench.config.sections import ProtocolSection
from bench.protocols.base import BenchProtocol
from bench.protocols.checks import CheckResult, at_most, within_pct
from bench.protocols.schedule import ramp_then_hold
from bench.protocols.trace import Trace


@dataclass(frozen=True)
class Ramp(BenchProtocol):
    """Acceptance: RMS tracking error (reference - sensor torque) over the ramp at most
    ``tracking_tolerance_nm``; after the ramp, over [ramp end + ``settle_s``, end], torque and
    speed means within tolerance."""

    NAME = "ramp"  # bench run NAME
    SUMMARY = "a linear load ramp, then held"

    @classmethod
    def build(cls, settings: ProtocolSection, tick_hz: float) -> Ramp:
        load = settings.load_torque_nm
        schedule = ramp_then_hold(
            settings, tick_hz,
            f"load ramp to {load:g} Nm at {settings.ramp_rate_nm_s:g} Nm/s",
            f"load ramp complete: {load:g} Nm held",
        )
        return cls(cls.NAME, settings, schedule)

    @property
    def ramp_end_s(self) -> float:
        return self.schedule.time_of(self.schedule.segments[0].end_tick)

    def metrics(self, trace: Trace) -> dict[str, Any]:
        on_ramp = trace.window(self.step_time_s, self.ramp_end_s)
        error = trace.load_reference_nm[on_ramp] - trace.torque_nm[on_ramp]
        held = trace.window(self.ramp_end_s + self.settings.settle_s)
        return {
            "ramp_start_s": self.step_time_s,
            "ramp_end_s": self.ramp_end_s,
            "tracking_error_rms_nm": rms(error),
            "tracking_error_mean_nm": mean(error),
            "held": {
                "torque_mean_nm": mean(trace.torque_nm[held]),
                "speed_mean_rad_s": mean(trace.speed_rad_s[held]),
            },
        }

    def acceptance(self, trace: Trace) -> list[CheckResult]:
        s = self.settings
        metrics = self.metrics(trace)
        return [
            at_most("ramp_tracking_error_rms", metrics["tracking_error_rms_nm"],
                    s.tracking_tolerance_nm, "Nm", "RMS of reference - sensor torque on the ramp"),
            within_pct("held_torque_mean", metrics["held"]["torque_mean_nm"], s.load_torque_nm,
                       s.torque_tolerance_pct, "Nm"),
            within_pct("held_speed_mean", metrics["held"]["speed_mean_rad_s"],
                       s.speed_reference_rad_s, s.speed_tolerance_pct, "rad/s"),
        ]
