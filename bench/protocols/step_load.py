"""``step-load``: the paper's §5 test. Speed reference from t = 0, a load step, hold to the end."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from bench.analysis.step_load import LOADED_DELAY_S, step_load_metrics
from bench.config.sections import ProtocolSection
from bench.protocols.base import BenchProtocol
from bench.protocols.checks import CheckResult, within_pct
from bench.protocols.schedule import Schedule, ScheduledEvent, Segment, ticks_at
from bench.protocols.trace import Trace


@dataclass(frozen=True)
class StepLoad(BenchProtocol):
    """Acceptance: loaded torque mean within ``torque_tolerance_pct`` of the load, loaded speed
    mean within ``speed_tolerance_pct`` of the reference, both over [step + 1 s, end] (the
    ``loaded`` window of ``bench analyze``)."""

    NAME = "step-load"  # bench run NAME
    SUMMARY = "the paper's test, a load step at constant speed"

    @classmethod
    def build(cls, settings: ProtocolSection, tick_hz: float) -> StepLoad:
        duration = ticks_at(settings.duration_s, tick_hz)
        step = ticks_at(settings.step_time_s, tick_hz)
        load = settings.load_torque_nm
        segments = (Segment(step, duration, load, load),)
        events = (ScheduledEvent(step, f"load step to {load:g} Nm"),)
        schedule = Schedule(tick_hz, duration, settings.speed_reference_rad_s, segments, events)
        return cls(cls.NAME, settings, schedule)

    def metrics(self, trace: Trace) -> dict[str, Any]:
        measured = trace.measured()
        return step_load_metrics(
            measured.t_s,
            measured.speed_rad_s,
            measured.torque_nm,
            step_time_s=self.step_time_s,
            speed_reference_rad_s=self.settings.speed_reference_rad_s,
            load_torque_nm=self.settings.load_torque_nm,
        )

    def acceptance(self, trace: Trace) -> list[CheckResult]:
        loaded = self.metrics(trace)["loaded"]
        s = self.settings
        window = f"over [step + {LOADED_DELAY_S:g} s, end]"
        return [
            within_pct("loaded_torque_mean", loaded["torque_mean_nm"], s.load_torque_nm,
                       s.torque_tolerance_pct, "Nm", f"sensor torque mean {window}"),
            within_pct("loaded_speed_mean", loaded["speed_mean_rad_s"], s.speed_reference_rad_s,
                       s.speed_tolerance_pct, "rad/s", f"speed recovered: mean {window}"),
        ]
