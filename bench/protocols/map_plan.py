"""The efficiency map's plan: the grid of speeds and torques clipped to the motor's
torque-speed envelope, the bench's ``[limits]`` and the brake, and the order it runs in.

Envelope: ``sim.losses.envelope_torque_nm`` (the drive's torque limit, and at speed the
largest i_q the bus has the voltage for); a point is kept below ``map_envelope_margin`` of it.
Order: speed by speed upwards, each speed's torques upwards, so the brake's heat rises through
the map and the speed changes least (the pauses that keep the brake below its rating are the
sequencer's, ``bench.protocols.efficiency_map``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from bench.config.sections import ProtocolSection
from sim.losses import envelope_torque_nm


@dataclass(frozen=True)
class MapPoint:
    """One grid point kept, in run order."""

    index: int
    speed_rad_s: float
    torque_nm: float


@dataclass(frozen=True)
class Dropped:
    speed_rad_s: float
    torque_nm: float
    reason: str


def plan_points(settings: ProtocolSection, config: Any) -> tuple[list[MapPoint], list[Dropped]]:
    """The grid's points kept (in run order) and dropped (with why)."""
    lim, brake = config.limits, config.brake
    kept: list[MapPoint] = []
    dropped: list[Dropped] = []
    for w in sorted(settings.map_speeds_rad_s):
        envelope = settings.map_envelope_margin * envelope_torque_nm(
            config.motor, config.inverter, config.control, config.mechanics, w)
        for t in sorted(settings.map_torques_nm):
            reason = ""
            if w > lim.max_speed_rad_s:
                reason = f"speed above limits.max_speed_rad_s = {lim.max_speed_rad_s:g}"
            elif t > lim.max_torque_nm:
                reason = f"torque above limits.max_torque_nm = {lim.max_torque_nm:g}"
            elif t * w > lim.max_power_w:
                reason = f"{t * w:.0f} W above limits.max_power_w = {lim.max_power_w:g}"
            elif t > brake.rated_torque_nm:
                reason = f"torque above the brake's rated {brake.rated_torque_nm:g} Nm"
            elif t > envelope:
                reason = (f"outside the motor's envelope ({envelope:.1f} Nm at this speed, "
                          f"{100 * settings.map_envelope_margin:g} % of it)")
            if reason:
                dropped.append(Dropped(w, t, reason))
            else:
                kept.append(MapPoint(len(kept), w, t))
    return kept, dropped
