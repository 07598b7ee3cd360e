"""Parameters of the simulated motor world, as frozen, validated models.

Each class is one table of a configuration file (``[motor]``, ``[inverter]``, ``[control]``,
``[ripple]``, ``[mechanics]``, ``[brake]``, ``[sensor]``). Units are in the field names. The
models validate physical possibility (no negative mass, no zero inductance); *consistency*
(does the inverter have the voltage?) is reported by ``bench check``, not refused here.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class Section(BaseModel):
    """Base of every configuration table: immutable, unknown keys refused, types strict, numbers
    finite (TOML's nan and inf are refused)."""

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)


class MotorParameters(Section):
    """The PMSM of eq. (9)-(12); Table 1 names in the comments."""

    name: str = ""
    description: str = ""
    inductance_d_h: float = Field(gt=0)  # L_d
    inductance_q_h: float = Field(gt=0)  # L_q
    resistance_ohm: float = Field(gt=0)  # R
    inertia_kg_m2: float = Field(gt=0)  # J (motor rotor alone, or rotor + wheel)
    pole_pairs: int = Field(gt=0)  # p
    flux_linkage_wb: float = Field(gt=0)  # lambda
    rated_power_w: float = Field(gt=0)  # P_e
    rated_speed_rpm: float = Field(gt=0)  # n
    rated_torque_nm: float | None = Field(default=None, gt=0)  # eq. (8); default P / omega
    viscous_friction_nm_s: float = Field(default=0.0, ge=0)  # F
    max_current_a: float | None = Field(default=None, gt=0)  # peak phase current limit
    mass_kg: float | None = Field(default=None, gt=0)  # m3 of Table 2
    # Lumped thermal model of the motor (copper loss in, convection to ambient out). The
    # defaults suit a 20 kg hub motor: about 9 kJ/K (steel and copper), 0.05 K/W to ambient.
    thermal_capacity_j_k: float = Field(default=9000.0, gt=0)
    thermal_resistance_k_w: float = Field(default=0.05, gt=0)
    ambient_temperature_c: float = 25.0
    # Losses (docs/losses.md). Copper: R(T) = R (1 + alpha (T - T_ref)), R stated at T_ref;
    # alpha of annealed copper, 1/254.5 K at 20 degC (IEC 60028). 0 keeps R constant.
    copper_temperature_coefficient_per_k: float = Field(default=0.00393, ge=0)
    resistance_reference_c: float = 20.0
    # Iron: hysteresis and classical eddy-current loss at rated speed and magnet flux (no
    # current), scaled with the electrical frequency (f, f^2) and the stator flux linkage
    # (|psi|^beta, |psi|^2): the Bertotti form without the excess term. 0 W: no iron loss.
    iron_hysteresis_loss_w: float = Field(default=0.0, ge=0)
    iron_eddy_loss_w: float = Field(default=0.0, ge=0)
    iron_flux_exponent: float = Field(default=2.0, gt=0)  # Steinmetz beta of the hysteresis term

    @property
    def rated_speed_rad_s(self) -> float:
        return self.rated_speed_rpm * 2.0 * math.pi / 60.0

    @property
    def rated_torque(self) -> float:
        """Rated torque in Nm: the configured value, else P / omega (eq. 8)."""
        if self.rated_torque_nm is not None:
            return self.rated_torque_nm
        return self.rated_power_w / self.rated_speed_rad_s

    @property
    def torque_constant_nm_a(self) -> float:
        """dT/di_q for a surface PMSM, 1.5 p lambda (eq. 10 with L_d = L_q)."""
        return 1.5 * self.pole_pairs * self.flux_linkage_wb

    def q_current_a(self, torque_nm: float) -> float:
        """i_q (A peak) that makes ``torque_nm`` with i_d = 0: T / (1.5 p lambda)."""
        return torque_nm / self.torque_constant_nm_a

    def copper_loss_w(self, i_d_a: float, i_q_a: float) -> float:
        """Stator copper loss 1.5 R (i_d^2 + i_q^2) in W (amplitude-invariant dq)."""
        return 1.5 * self.resistance_ohm * (i_d_a * i_d_a + i_q_a * i_q_a)


class InverterParameters(Section):
    """Voltage source feeding the motor: ideal (unlimited) or limited by the DC bus."""

    kind: Literal["ideal", "limited"] = "ideal"
    dc_bus_v: float = Field(default=72.0, gt=0)
    modulation_index: float = Field(default=1.0, gt=0, le=1.0)  # 1.0 = linear SVPWM limit
    # DC source: open-circuit voltage dc_bus_v behind this resistance (0: a stiff bus).
    source_resistance_ohm: float = Field(default=0.0, ge=0)
    # Losses of the two-level bridge (docs/losses.md), all 0 by default (a lossless bridge).
    # Conduction per device: a threshold voltage and an on-resistance (a MOSFET: 0 V, R_ds(on)).
    device_threshold_v: float = Field(default=0.0, ge=0)
    device_resistance_ohm: float = Field(default=0.0, ge=0)
    # Switching: E_on + E_off (+ E_rr) of one device per PWM period at the reference voltage and
    # current of its datasheet, scaled linearly with the DC voltage and the current.
    switching_frequency_hz: float = Field(default=16000.0, gt=0)
    switching_energy_j: float = Field(default=0.0, ge=0)
    switching_reference_v: float = Field(default=48.0, gt=0)
    switching_reference_a: float = Field(default=100.0, gt=0)

    @property
    def switching_loss_w_per_v_a(self) -> float:
        """Switching loss of the bridge per volt of DC bus and ampere of peak phase current:
        6 devices, each switching in its half period at a mean current of 2 I / pi, i.e. I / pi
        over the whole period: (6 / pi) f E / (V_ref I_ref)."""
        return (6.0 / math.pi) * self.switching_frequency_hz * self.switching_energy_j / (
            self.switching_reference_v * self.switching_reference_a)

    @property
    def max_phase_voltage_v(self) -> float:
        """Largest peak phase voltage in linear space-vector modulation: Vdc / sqrt(3)."""
        return self.modulation_index * self.dc_bus_v / math.sqrt(3.0)


class ControlParameters(Section):
    """Double closed-loop vector control (speed PI outside, i_d / i_q PI inside)."""

    control_hz: float = Field(default=10_000.0, gt=0)
    current_bandwidth_hz: float = Field(default=1000.0, gt=0)
    speed_bandwidth_hz: float = Field(default=40.0, gt=0)
    speed_filter_hz: float = Field(default=2000.0, gt=0)
    speed_kp: float | None = Field(default=None, gt=0)
    speed_ki: float | None = Field(default=None, ge=0)
    current_kp: float | None = Field(default=None, gt=0)
    current_ki: float | None = Field(default=None, ge=0)
    torque_limit_nm: float | None = Field(default=None, gt=0)
    # Rate limit of the speed reference (rad/s^2); None applies a reference step at once.
    speed_ramp_rad_s2: float | None = Field(default=None, gt=0)
    decoupling: bool = True  # feed-forward of the dq cross-coupling and back-EMF


class RippleParameters(Section):
    """Modelled causes of torque ripple; all zero is the ideal dq model."""

    cogging_order: int = Field(default=0, ge=0)  # per mechanical revolution; 0 = none
    cogging_amplitude_nm: float = Field(default=0.0, ge=0)
    flux_h5_pu: float = Field(default=0.0, ge=0)  # 5th flux-linkage harmonic / lambda
    flux_h7_pu: float = Field(default=0.0, ge=0)  # 7th flux-linkage harmonic / lambda
    current_offset_a: float = Field(default=0.0)  # phase-a current sensor offset
    current_gain_error: float = Field(default=0.0, gt=-1.0, lt=1.0)  # phase-b gain mismatch


class MechanicsParameters(Section):
    """The shaft train on the bench: motor rotor, coupling, sensor shaft, brake rotor."""

    coupling: Literal["stiff", "two_mass"] = "stiff"
    load_inertia_kg_m2: float = Field(default=0.0, ge=0)  # sensor shaft + brake rotor
    coupling_stiffness_nm_rad: float = Field(default=2.0e4, gt=0)
    coupling_damping_nm_s_rad: float = Field(default=5.0, ge=0)
    drag_torque_nm: float = Field(default=0.0, ge=0)  # no-load drag (the paper measured ~2 Nm)
    # Coulomb torques (drag, brake) fade to zero below about this slip speed (a smooth sign).
    friction_smoothing_rad_s: float = Field(default=2.0, gt=0)

    @model_validator(mode="after")
    def _two_mass_needs_a_load(self) -> MechanicsParameters:
        if self.coupling == "two_mass" and self.load_inertia_kg_m2 <= 0:
            raise ValueError("coupling 'two_mass' needs load_inertia_kg_m2 > 0")
        return self


class BrakeParameters(Section):
    """Magnetic-powder brake: excitation current to torque, coil, heat, cooling water."""

    rated_torque_nm: float = Field(default=200.0, gt=0)
    rated_current_a: float = Field(default=2.0, gt=0)
    coil_resistance_ohm: float = Field(default=12.0, gt=0)
    coil_inductance_h: float = Field(default=0.6, gt=0)
    hysteresis_nm: float = Field(default=0.0, ge=0)
    water_inlet_c: float = 20.0
    water_flow_l_min: float = Field(default=4.0, ge=0)
    max_temperature_c: float = Field(default=120.0, gt=0)
    # Static curve T(i) = rated * tanh(i / i_sat) / tanh(i_rated / i_sat); None: 1.5 x rated.
    saturation_current_a: float | None = Field(default=None, gt=0)
    max_current_a: float | None = Field(default=None, gt=0)  # None: 1.25 x rated current
    supply_voltage_v: float = Field(default=48.0, gt=0)  # the load controller's coil supply
    current_loop_bandwidth_hz: float = Field(default=50.0, gt=0)
    torque_loop_hz: float = Field(default=1000.0, gt=0)  # the load controller's torque loop rate
    torque_loop_kp_a_nm: float = Field(default=0.002, ge=0)
    torque_loop_ki_a_nm_s: float = Field(default=0.3, ge=0)
    thermal_capacity_j_k: float = Field(default=15000.0, gt=0)  # rotor, coil and housing
    water_heat_transfer_w_k: float = Field(default=500.0, ge=0)  # UA of the water jacket
    ambient_loss_w_k: float = Field(default=2.0, ge=0)
    ambient_temperature_c: float = 25.0

    @property
    def saturation_current(self) -> float:
        return self.saturation_current_a or 1.5 * self.rated_current_a

    @property
    def max_current(self) -> float:
        return self.max_current_a or 1.25 * self.rated_current_a


class SensorParameters(Section):
    """Speed & torque sensor: what the instrument measures and serves."""

    sample_hz: float = Field(default=1000.0, gt=0)
    bandwidth_hz: float = Field(default=500.0, gt=0)
    torque_noise_nm: float = Field(default=0.0, ge=0)
    speed_noise_rad_s: float = Field(default=0.0, ge=0)
    torque_resolution_nm: float = Field(default=0.01, gt=0)
    speed_resolution_rpm: float = Field(default=0.1, gt=0)
    range_nm: float = Field(default=500.0, gt=0)
