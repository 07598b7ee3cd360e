"""Where the drive's power goes: copper, iron, inverter and DC source (docs/losses.md).

- Copper: ``R(T) = R_ref (1 + alpha (T - T_ref))`` with the winding temperature of the
  motor's thermal model; the loss ``1.5 R(T) (i_d^2 + i_q^2)`` (amplitude-invariant dq).
- Iron: the Bertotti form without its excess term, ``P = P_h (f / f_r) (psi / lambda)^beta +
  P_e (f / f_r)^2 (psi / lambda)^2`` with ``psi = |(lambda + L_d i_d, L_q i_q)|`` the stator
  flux linkage and ``P_h``, ``P_e`` the two terms at rated speed with magnet flux alone. It acts
  on the rotor as a loss torque ``P / omega_m`` (the hysteresis part a smooth Coulomb torque).
- Inverter (two-level bridge, per leg one device conducting the phase current at a time):
  conduction ``(6 / pi) V_0 |i| + 1.5 R_on |i|^2``, switching ``k_sw V_dc |i|`` (``|i|`` the
  peak phase current, ``k_sw`` from :attr:`sim.parameters.InverterParameters.
  switching_loss_w_per_v_a`).
- DC source: ``V_dc = (V_0 + sqrt(V_0^2 - 4 R_s P_dc)) / 2`` (open-circuit voltage behind
  ``R_s``; ``V_dc = V_0`` for a stiff bus).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.foc import controller_gains
from sim.jit import physics_jit
from sim.parameters import (
    ControlParameters,
    InverterParameters,
    MechanicsParameters,
    MotorParameters,
)


@physics_jit
def winding_resistance(r_ref: float, alpha: float, temperature_c: float, ref_c: float) -> float:
    """Phase resistance at the winding temperature (ohm)."""
    return r_ref * (1.0 + alpha * (temperature_c - ref_c))


@physics_jit
def iron_loss_torque(
    i_d: float, i_q: float, omega_m: float, flux: float, l_d: float, l_q: float,
    k_h: float, k_e: float, beta: float, smoothing_rad_s: float,
) -> float:
    """The iron loss as a torque on the rotor (Nm, opposing ``omega_m``): ``k_h`` Nm of
    hysteresis and ``k_e`` Nm s/rad of eddy current at magnet flux, scaled by the flux ratio."""
    if k_h == 0.0 and k_e == 0.0:
        return 0.0
    psi_d = flux + l_d * i_d
    psi_q = l_q * i_q
    ratio2 = (psi_d * psi_d + psi_q * psi_q) / (flux * flux)
    hysteresis = k_h * ratio2 ** (0.5 * beta) * math.tanh(omega_m / smoothing_rad_s)
    return hysteresis + k_e * ratio2 * omega_m


@physics_jit
def inverter_loss(i_d: float, i_q: float, v_dc: float, v0: float, r_on: float,
                  k_sw: float) -> float:
    """Conduction and switching loss of the bridge (W) at the dq currents and the DC voltage."""
    i_sq = i_d * i_d + i_q * i_q
    i_pk = math.sqrt(i_sq)
    return (6.0 / math.pi) * v0 * i_pk + 1.5 * r_on * i_sq + k_sw * v_dc * i_pk


@physics_jit
def bus_voltage(v_open: float, r_source: float, p_dc: float) -> float:
    """DC bus voltage (V) behind the source resistance at the inverter input power ``p_dc``;
    half the open-circuit voltage (the source's power limit) if ``p_dc`` is more than it gives."""
    if r_source == 0.0:
        return v_open
    disc = v_open * v_open - 4.0 * r_source * p_dc
    if disc <= 0.0:
        return 0.5 * v_open
    return 0.5 * (v_open + math.sqrt(disc))


@dataclass(frozen=True)
class SteadyPoint:
    """The motor and drive in steady state at one speed and shaft torque, i_d = 0 (W, A, V)."""

    speed_rad_s: float
    torque_nm: float
    i_q_a: float
    winding_temperature_c: float
    dc_bus_v: float
    copper_w: float
    iron_w: float
    friction_w: float
    inverter_w: float

    @property
    def shaft_w(self) -> float:
        return self.speed_rad_s * self.torque_nm

    @property
    def losses_w(self) -> float:
        return self.copper_w + self.iron_w + self.friction_w + self.inverter_w

    @property
    def dc_w(self) -> float:
        return self.shaft_w + self.losses_w

    @property
    def efficiency(self) -> float:
        """Shaft power over inverter input power (ISO 21782-2's drive efficiency)."""
        return self.shaft_w / self.dc_w if self.dc_w > 0 else math.nan


def steady_point(motor: MotorParameters, inverter: InverterParameters, speed_rad_s: float,
                 torque_nm: float, winding_temperature_c: float | None = None) -> SteadyPoint:
    """The world's losses in steady state (the same functions as the kernel): i_q makes the
    shaft torque plus friction and iron torque; the winding at ``winding_temperature_c``, or
    (None) at the temperature its copper and iron loss heat it to through the motor's thermal
    resistance (a fixed point; a preset whose losses run away stops at 1000 degC)."""
    w, m = speed_rad_s, motor
    k_h = m.iron_hysteresis_loss_w / m.rated_speed_rad_s
    k_e = m.iron_eddy_loss_w / m.rated_speed_rad_s ** 2
    smoothing = 2.0  # the friction smoothing speed's default; tanh(w / 2) is 1 at any real speed
    i_q, temperature, v_dc = 0.0, m.ambient_temperature_c, inverter.dc_bus_v
    copper = iron = inverter_w = 0.0
    for _ in range(100):
        t_fe = iron_loss_torque(0.0, i_q, w, m.flux_linkage_wb, m.inductance_d_h,
                                m.inductance_q_h, k_h, k_e, m.iron_flux_exponent, smoothing)
        i_q = (torque_nm + m.viscous_friction_nm_s * w + t_fe) / m.torque_constant_nm_a
        r = winding_resistance(m.resistance_ohm, m.copper_temperature_coefficient_per_k,
                               temperature, m.resistance_reference_c)
        copper = 1.5 * r * i_q * i_q
        iron = t_fe * w
        inverter_w = inverter_loss(0.0, i_q, v_dc, inverter.device_threshold_v,
                                   inverter.device_resistance_ohm,
                                   inverter.switching_loss_w_per_v_a)
        dc = torque_nm * w + m.viscous_friction_nm_s * w * w + iron + copper + inverter_w
        v_dc = bus_voltage(inverter.dc_bus_v, inverter.source_resistance_ohm, dc)
        if winding_temperature_c is not None:
            temperature = winding_temperature_c
        else:
            temperature = min(1000.0, m.ambient_temperature_c
                              + m.thermal_resistance_k_w * (copper + iron))
    return SteadyPoint(w, torque_nm, i_q, temperature, v_dc, copper, iron,
                       m.viscous_friction_nm_s * w * w, inverter_w)


VOLTAGE_HEADROOM = 0.9  # of the bus's phase voltage the envelope allows (current-loop headroom)


def envelope_torque_nm(motor: MotorParameters, inverter: InverterParameters,
                       control: ControlParameters, mechanics: MechanicsParameters,
                       speed_rad_s: float) -> float:
    """The most torque the motor and drive give at ``speed_rad_s`` (Nm, steady state, surface
    PMSM, i_d = 0): the drive's torque limit (``sim.foc``: the current limit times K_t) and, with
    a limited inverter, the largest i_q whose voltage ``sqrt((R i + w_e lambda)^2 + (w_e L_q
    i)^2)`` fits 90 % of ``modulation_index * V_dc / sqrt(3)``."""
    m = motor
    limit = controller_gains(m, control, mechanics).torque_limit_nm
    if inverter.kind == "limited":
        v = VOLTAGE_HEADROOM * inverter.max_phase_voltage_v
        w_e = m.pole_pairs * speed_rad_s
        r, lam, lq = m.resistance_ohm, m.flux_linkage_wb, m.inductance_q_h
        a = r * r + (w_e * lq) ** 2
        b = 2.0 * r * w_e * lam
        c = (w_e * lam) ** 2 - v * v
        disc = b * b - 4.0 * a * c
        i_max = (-b + math.sqrt(disc)) / (2.0 * a) if disc >= 0 else 0.0
        limit = min(limit, max(0.0, i_max) * m.torque_constant_nm_a)
    return limit
