"""What every bench protocol offers the runner: setpoints per tick, metrics and acceptance checks.

A protocol's setpoints come from its fixed :class:`Schedule` (``setpoints`` below), unless the
protocol overrides ``setpoints``: then it chooses each tick's speed and load reference from
what was measured (a point that settles moves on, a run may end before its schedule's last
tick, which is the longest it may last), and may declare measurement windows (``Window``).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from bench.config.sections import ProtocolSection
from bench.protocols.checks import CheckResult
from bench.protocols.schedule import Schedule
from bench.protocols.trace import Trace


@dataclass(frozen=True)
class Measured:
    """What the loop read this tick (NaN where a reading failed or is not there yet)."""

    t_s: float
    torque_nm: float = math.nan
    speed_rad_s: float = math.nan
    brake_temperature_c: float = math.nan  # the brake monitor's latest coil temperature
    dc_power_frames: int = 0  # the drive's DRIVE_POWER frames received so far


@dataclass(frozen=True)
class Window:
    """A measurement window a protocol declares (recorded on ``/bench/windows``)."""

    index: int
    speed_reference_rad_s: float
    load_reference_nm: float
    t_start_s: float
    t_end_s: float
    settled: bool


@dataclass(frozen=True)
class Setpoint:
    """One tick's references, the events to log at it, a finished window to record, and the
    tick's values of the protocol's ``TRACE_COLUMNS`` (in that order)."""

    speed_rad_s: float
    load_nm: float
    events: tuple[str, ...] = ()
    window: Window | None = None
    columns: tuple[float, ...] = ()


@dataclass(frozen=True)
class BenchProtocol(ABC):
    """A protocol built from its ``[protocol]`` table for one tick rate."""

    NAME: ClassVar[str]  # its ``bench run NAME`` (bench.protocols.PROTOCOLS)
    SUMMARY: ClassVar[str]  # its one line of ``bench run --help``
    # the further columns of its Trace (beyond the loop's five), each tick's values given by
    # its setpoints (``Setpoint.columns``) and filled in by the loop
    TRACE_COLUMNS: ClassVar[tuple[str, ...]] = ()

    name: str
    settings: ProtocolSection
    schedule: Schedule

    @classmethod
    def build(cls, settings: ProtocolSection, tick_hz: float) -> BenchProtocol:
        """The protocol of ``settings`` on a ``tick_hz`` grid (before ``fitted``)."""
        raise NotImplementedError

    @property
    def step_time_s(self) -> float:
        """The first load change, aligned to its tick."""
        return self.schedule.time_of(self.step_tick)

    @property
    def step_tick(self) -> int:
        starts = [s.start_tick for s in self.schedule.segments]
        return min(starts, default=0)

    def fitted(self, config: Any) -> BenchProtocol:
        """The protocol fitted to a bench (``bench.config.Config``: its motor, its limits);
        the schedule-based protocols need nothing of it."""
        return self

    def preflight_lines(self) -> list[str]:
        """What the pre-flight says of the plan, one line each (printed and logged)."""
        return []

    def setpoints(self, tick: int, measured: Measured) -> Setpoint | None:
        """The references for ``tick`` (None: the run is complete). Default: the schedule's."""
        if tick >= self.schedule.duration_ticks:
            return None
        return Setpoint(self.schedule.speed_reference_rad_s, self.schedule.load_reference_nm(tick),
                        tuple(e.message for e in self.schedule.events_at(tick)))

    def write_outputs(self, run_dir: Path) -> dict[str, str]:
        """Files made from the finished recording ``run_dir/run.mcap`` (name -> path); none."""
        return {}

    @abstractmethod
    def metrics(self, trace: Trace) -> dict[str, Any]:
        """The protocol's measured figures (JSON-ready, NaN where not measurable)."""

    @abstractmethod
    def acceptance(self, trace: Trace) -> list[CheckResult]:
        """The pass/fail checks of the protocol, with their limits."""
