"""The efficiency map's plan: the grid of speeds and torques clipped to the motor's
torque-speed envelope, the bench's ``[limits]`` and the brake, and the order it runs in.

Envelope (surface PMSM, i_d = 0, steady state): the drive's torque limit (``sim.foc``'s, the
current limit times K_t) and, at speed, the largest i_q whose voltage
``sqrt((R i + w_e lambda)^2 + (w_e L_q i)^2)`` the bus gives (``modulation_index * V_dc /
sqrt(3)``, 90 % of it: the current loop's headroom); a point is kept below
``map_envelope_margin`` of it. Order: speed by speed upwards, each speed's torques upwards, so
the brake's heat rises through the map and the speed changes least (the pauses that keep the
brake below its rating are the sequencer's, ``bench.protocols.efficiency_map``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from bench.config.sections import ProtocolSection
from sim.foc import controller_gains

VOLTAGE_HEADROOM = 0.9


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


def envelope_torque_nm(config: Any, speed_rad_s: float) -> float:
    """The most shaft torque the motor and drive give at ``speed_rad_s`` (Nm, steady state)."""
    m, inv = config.motor, config.inverter
    gains = controller_gains(m, config.control, config.mechanics)
    limit = gains.torque_limit_nm
    if inv.kind == "limited":
        v = VOLTAGE_HEADROOM * inv.max_phase_voltage_v
        w_e = m.pole_pairs * speed_rad_s
        r, lam, lq = m.resistance_ohm, m.flux_linkage_wb, m.inductance_q_h
        a = r * r + (w_e * lq) ** 2
        b = 2.0 * r * w_e * lam
        c = (w_e * lam) ** 2 - v * v
        disc = b * b - 4.0 * a * c
        i_max = (-b + math.sqrt(disc)) / (2.0 * a) if disc >= 0 else 0.0
        limit = min(limit, max(0.0, i_max) * m.torque_constant_nm_a)
    return limit


def plan_points(settings: ProtocolSection, config: Any) -> tuple[list[MapPoint], list[Dropped]]:
    """The grid's points kept (in run order) and dropped (with why)."""
    lim, brake = config.limits, config.brake
    kept: list[MapPoint] = []
    dropped: list[Dropped] = []
    for w in sorted(settings.map_speeds_rad_s):
        envelope = settings.map_envelope_margin * envelope_torque_nm(config, w)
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
