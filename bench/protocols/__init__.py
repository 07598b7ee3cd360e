"""Bench protocols: schedules on the tick grid, metrics, and acceptance checks with limits.

``build_protocol(name, settings, tick_hz)`` gives the protocol a ``bench run NAME`` runs.
"""

from __future__ import annotations

from bench.config.sections import ProtocolSection
from bench.errors import ConfigError
from bench.protocols.base import BenchProtocol
from bench.protocols.brake_map import BrakeMap
from bench.protocols.checks import CheckResult, all_passed, at_least, at_most, within_pct
from bench.protocols.coast_down import CoastDown
from bench.protocols.hold import Hold
from bench.protocols.load_sweep import LoadSweep
from bench.protocols.ramp import Ramp
from bench.protocols.schedule import Schedule, ScheduledEvent, Segment, ticks_at
from bench.protocols.step_load import StepLoad
from bench.protocols.trace import Trace

PROTOCOLS: dict[str, type[BenchProtocol]] = {
    "step-load": StepLoad,
    "load-sweep": LoadSweep,
    "ramp": Ramp,
    "hold": Hold,
    "coast-down": CoastDown,
    "brake-map": BrakeMap,
}


def build_protocol(name: str, settings: ProtocolSection, tick_hz: float,
                   source: str = "[protocol]") -> BenchProtocol:
    """The protocol ``name`` for ``settings`` on a ``tick_hz`` grid; a schedule with no tick
    or a step outside the run is a ConfigError naming ``source``."""
    if name not in PROTOCOLS:
        raise ConfigError(source, "protocol.name", f"unknown protocol {name!r}; "
                          f"one of {', '.join(PROTOCOLS)}")
    protocol = PROTOCOLS[name].build(settings, tick_hz)  # type: ignore[attr-defined]
    schedule = protocol.schedule
    if schedule.duration_ticks < 1:
        raise ConfigError(source, "protocol.duration_s",
                          f"{settings.duration_s:g} s is shorter than one tick at {tick_hz:g} Hz")
    changes = schedule.segments or schedule.drive_off_tick is not None
    if protocol.step_tick >= schedule.duration_ticks and changes:
        raise ConfigError(source, "protocol.step_time_s",
                          f"{settings.step_time_s:g} s is not before the end of the run "
                          f"({schedule.duration_s:g} s)")
    return protocol


__all__ = [
    "PROTOCOLS",
    "BenchProtocol",
    "BrakeMap",
    "CheckResult",
    "CoastDown",
    "Hold",
    "LoadSweep",
    "Ramp",
    "Schedule",
    "ScheduledEvent",
    "Segment",
    "StepLoad",
    "Trace",
    "all_passed",
    "at_least",
    "at_most",
    "build_protocol",
    "ticks_at",
    "within_pct",
]
