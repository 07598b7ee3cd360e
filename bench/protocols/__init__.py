"""Bench protocols: schedules on the tick grid, metrics, and acceptance checks with limits.

``build_protocol(name, settings, tick_hz)`` gives the protocol a ``bench run NAME`` runs.
"""

from __future__ import annotations

from typing import Any

from bench.config.sections import ProtocolSection
from bench.errors import ConfigError
from bench.protocols.base import BenchProtocol
from bench.protocols.brake_map import BrakeMap
from bench.protocols.checks import CheckResult, all_passed, at_least, at_most, within_pct
from bench.protocols.coast_down import CoastDown
from bench.protocols.efficiency_map import EfficiencyMap
from bench.protocols.hold import Hold
from bench.protocols.load_sweep import LoadSweep
from bench.protocols.ramp import Ramp
from bench.protocols.schedule import Schedule, ScheduledEvent, Segment, ticks_at
from bench.protocols.step_load import StepLoad
from bench.protocols.trace import Trace

# name -> protocol class, in the order ``bench run --help`` lists them: one entry a protocol
PROTOCOLS: dict[str, type[BenchProtocol]] = {
    protocol.NAME: protocol
    for protocol in (StepLoad, LoadSweep, Ramp, Hold, EfficiencyMap, CoastDown, BrakeMap)}


def build_protocol(name: str, settings: ProtocolSection, tick_hz: float,
                   source: str = "[protocol]", bench: Any = None) -> BenchProtocol:
    """The protocol ``name`` for ``settings`` on a ``tick_hz`` grid, fitted to ``bench`` (a
    ``bench.config.Config``) when given; a schedule with no tick or a step outside the run is a
    ConfigError naming ``source``."""
    if name not in PROTOCOLS:
        raise ConfigError(source, "protocol.name", f"unknown protocol {name!r}; "
                          f"one of {', '.join(PROTOCOLS)}")
    protocol: BenchProtocol = PROTOCOLS[name].build(settings, tick_hz)
    if bench is not None:
        try:
            protocol = protocol.fitted(bench)
        except ConfigError as exc:
            raise ConfigError(source, exc.key, exc.message) from None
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
    "EfficiencyMap",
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
