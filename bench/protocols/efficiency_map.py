"""``efficiency-map``: the motor and drive's efficiency over a grid of speeds and torques.

Per point (in the plan's order, ``bench.protocols.map_plan``): if the brake is hotter than
``map_brake_pause_c``, first a pause unloaded at the present speed until it is below
``map_brake_resume_c``; then the speed and load references ramp linearly to the point over
``map_ramp_s``; then it must settle: the sensor's speed and torque within their bands for
``map_settle_hold_s`` (a point not settled within ``map_settle_timeout_s`` is recorded as not
settled and skipped); then the references are held over a whole number of electrical periods,
at least ``map_average_s``. Each point's window goes to ``/bench/windows``; the table
(``efficiency.parquet``) and the contour map are computed from the recording afterwards
(``bench.analysis.efficiency``), as ``bench analyze`` does again. Acceptance: every kept point
settled and had the drive's DC bus frames over its window.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench.config.sections import ProtocolSection
from bench.errors import ConfigError
from bench.protocols.base import BenchProtocol, Measured, Setpoint, Window
from bench.protocols.checks import CheckResult, at_least
from bench.protocols.map_plan import Dropped, MapPoint, plan_points
from bench.protocols.schedule import Schedule
from bench.protocols.trace import Trace

FRAMES_NEEDED = 0.8  # of a window's DRIVE_POWER frames (one per 10 ms) that must have come
FRAME_PERIOD_S = 0.01  # DRIVE_POWER's period in the shipped DBC (docs/can.md)


@dataclass
class _Sequencer:
    """The map's progress through its points (one per run: the protocol is built per run)."""

    points: list[MapPoint]
    settings: ProtocolSection
    pole_pairs: int
    period_s: float  # the tick
    phase: str = "start"  # start | cool | ramp | settle | average
    index: int = 0
    speed: float = 0.0  # the references now
    load: float = 0.0
    origin: tuple[float, float] = (0.0, 0.0)
    since_s: float = 0.0  # start of the phase
    in_band_s: float | None = None
    window: tuple[float, float] = (0.0, 0.0)
    frames_at_start: int = 0
    paused_s: float = 0.0
    results: list[dict[str, Any]] = field(default_factory=list)

    def step(self, m: Measured) -> Setpoint | None:
        if self.index >= len(self.points):
            return None
        s, p, t = self.settings, self.points[self.index], m.t_s
        events: list[str] = []
        window: Window | None = None
        if self.phase == "start":
            if m.brake_temperature_c > s.map_brake_pause_c and self.paused_s < s.map_max_pause_s:
                self._enter("cool", t)
                events.append(f"pause: brake at {m.brake_temperature_c:.1f} degC, unloaded "
                              f"until below {s.map_brake_resume_c:g} degC")
            else:
                self._enter("ramp", t)
                events.append(f"map point {p.index + 1}/{len(self.points)}: "
                              f"{p.speed_rad_s:g} rad/s, {p.torque_nm:g} Nm")
        if self.phase == "cool":
            self.load = max(0.0, self.origin[1] * (1.0 - (t - self.since_s) / s.map_ramp_s))
            self.paused_s += self.period_s
            if m.brake_temperature_c < s.map_brake_resume_c or self.paused_s >= s.map_max_pause_s:
                self._enter("ramp", t)
                events.append(f"map point {p.index + 1}/{len(self.points)}: "
                              f"{p.speed_rad_s:g} rad/s, {p.torque_nm:g} Nm (after a pause)")
        elif self.phase == "ramp":
            f = min(1.0, (t - self.since_s) / s.map_ramp_s)
            self.speed = self.origin[0] + f * (p.speed_rad_s - self.origin[0])
            self.load = self.origin[1] + f * (p.torque_nm - self.origin[1])
            if f >= 1.0:
                self._enter("settle", t)
                self.in_band_s = None
        elif self.phase == "settle":
            in_band = (abs(m.speed_rad_s - p.speed_rad_s) <= s.map_settle_speed_band_rad_s
                       and abs(m.torque_nm - p.torque_nm) <= s.map_settle_torque_band_nm)
            self.in_band_s = (self.in_band_s if self.in_band_s is not None else t) \
                if in_band else None
            if self.in_band_s is not None and t - self.in_band_s >= s.map_settle_hold_s - 1e-9:
                f_e = self.pole_pairs * p.speed_rad_s / (2.0 * math.pi)
                periods = math.ceil(s.map_average_s * f_e - 1e-9)
                self.window = (t, t + periods / f_e)
                self.frames_at_start = m.dc_power_frames
                self._enter("average", t)
            elif t - self.since_s > s.map_settle_timeout_s:
                window = Window(p.index, p.speed_rad_s, p.torque_nm, self.since_s, t, False)
                events.append(f"map point {p.index + 1}: did not settle within "
                              f"{s.map_settle_timeout_s:g} s (speed {m.speed_rad_s:.2f} rad/s, "
                              f"torque {m.torque_nm:.2f} Nm): skipped")
                self._finish(p, window, "not settled", t)
        elif self.phase == "average" and t >= self.window[1] - 1e-9:
            expected = max(1, math.floor((self.window[1] - self.window[0]) / FRAME_PERIOD_S))
            frames = m.dc_power_frames - self.frames_at_start
            status = "measured" if frames >= FRAMES_NEEDED * expected else "no electrical power"
            window = Window(p.index, p.speed_rad_s, p.torque_nm, *self.window, True)
            events.append(f"map point {p.index + 1}: averaged over [{self.window[0]:.3f}, "
                          f"{self.window[1]:.3f}] s ({frames} DC bus frames): {status}")
            self._finish(p, window, status, t)
        return Setpoint(self.speed, self.load, tuple(events), window,
                        (float(p.index), self.speed))

    def _enter(self, phase: str, t: float) -> None:
        self.phase, self.since_s, self.origin = phase, t, (self.speed, self.load)

    def _finish(self, p: MapPoint, window: Window, status: str, t: float) -> None:
        self.results.append({"index": p.index, "speed_rad_s": p.speed_rad_s,
                             "torque_nm": p.torque_nm, "t_start_s": window.t_start_s,
                             "t_end_s": window.t_end_s, "settled": window.settled,
                             "status": status})
        self.index += 1
        self._enter("start", t)


@dataclass(frozen=True)
class EfficiencyMap(BenchProtocol):
    """The map over ``map_speeds_rad_s`` x ``map_torques_nm`` (see the module docstring)."""

    NAME = "efficiency-map"  # bench run NAME
    SUMMARY = "efficiency over a grid of speeds and torques, from the DC bus to the shaft"
    # each tick: the grid point it is at (MapPoint.index) and the speed reference it commands
    TRACE_COLUMNS = ("point_index", "speed_reference_rad_s")

    kept: tuple[MapPoint, ...] = ()
    dropped: tuple[Dropped, ...] = ()
    sequencer: _Sequencer | None = None

    @classmethod
    def build(cls, settings: ProtocolSection, tick_hz: float) -> EfficiencyMap:
        """The grid alone (no bench yet: ``fitted`` clips it and sizes the run)."""
        schedule = Schedule(tick_hz, 1, max(settings.map_speeds_rad_s), ())
        return cls(cls.NAME, settings, schedule)

    def fitted(self, config: Any) -> EfficiencyMap:
        s = self.settings
        kept, dropped = plan_points(s, config)
        if not kept:
            why = "; ".join(f"{d.torque_nm:g} Nm at {d.speed_rad_s:g} rad/s: {d.reason}"
                            for d in dropped[:3])
            raise ConfigError("[protocol]", "protocol.map_torques_nm",
                              f"no point of the grid is inside the motor's envelope and the "
                              f"limits ({why})")
        per_point = s.map_ramp_s + s.map_settle_timeout_s + 2.0 * s.map_average_s + 0.1
        longest = len(kept) * per_point + s.map_max_pause_s + 1.0
        tick_hz = self.schedule.tick_hz
        speed = max((p.speed_rad_s for p in kept), default=0.0)
        schedule = Schedule(tick_hz, math.ceil(longest * tick_hz), speed, ())
        sequencer = _Sequencer(list(kept), s, config.motor.pole_pairs, 1.0 / tick_hz)
        return EfficiencyMap(self.name, s, schedule, tuple(kept), tuple(dropped), sequencer)

    def preflight_lines(self) -> list[str]:
        lines = [f"efficiency map: {len(self.kept)} points kept, {len(self.dropped)} dropped"]
        lines += [f"  kept {p.index + 1}: {p.speed_rad_s:g} rad/s, {p.torque_nm:g} Nm"
                  for p in self.kept]
        lines += [f"  dropped: {d.speed_rad_s:g} rad/s, {d.torque_nm:g} Nm: {d.reason}"
                  for d in self.dropped]
        return lines

    def setpoints(self, tick: int, measured: Measured) -> Setpoint | None:
        if self.sequencer is None or tick >= self.schedule.duration_ticks:
            return None
        return self.sequencer.step(measured)

    def write_outputs(self, run_dir: Path) -> dict[str, str]:
        from bench.analysis.efficiency import write_efficiency_outputs

        return write_efficiency_outputs(run_dir / "run.mcap", run_dir)

    def metrics(self, trace: Trace) -> dict[str, Any]:
        results = self.sequencer.results if self.sequencer is not None else []
        return {
            "map_points": results,
            "map_points_kept": len(self.kept),
            "map_points_dropped": [vars(d) for d in self.dropped],
            "map_points_settled": sum(1 for r in results if r["settled"]),
            "map_points_measured": sum(1 for r in results if r["status"] == "measured"),
        }

    def acceptance(self, trace: Trace) -> list[CheckResult]:
        m = self.metrics(trace)
        kept = float(m["map_points_kept"])
        return [
            at_least("map_points_settled", float(m["map_points_settled"]), kept, "points",
                     "every kept point settled within its timeout"),
            at_least("map_points_measured", float(m["map_points_measured"]), kept, "points",
                     "every kept point averaged with the drive's DC bus frames"),
        ]
