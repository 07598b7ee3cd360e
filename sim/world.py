"""The simulated bench's physical world: motor and drive, shaft train, brake and load
controller, cooling water and torque sensor, advanced by an integer number of control steps.

Time is the integer ``step_count``; ``time_s = step_count / control_hz`` exactly, so protocol
events (``steps_for(seconds)``) land on step boundaries at any control rate. Commands
(``set_drive``, ``set_load``, ``set_cooling``) take effect from the next step. The contract is
in docs/architecture.md ("The simulated world").
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sim import kernel as k
from sim.foc import controller_gains
from sim.mechanics import substeps_per_control_step
from sim.parameters import (
    BrakeParameters,
    ControlParameters,
    InverterParameters,
    MechanicsParameters,
    MotorParameters,
    RippleParameters,
    SensorParameters,
)
from sim.sensor import SensorReading, lowpass_coefficient, samples_done
from sim.sensor_buffer import SampleBuffer, SampleWindow
from sim.thermal import water_capacity_rate_w_k, water_conductance_w_k
from wire.registers import LoadMode

__all__ = ["LoadMode", "SampleWindow", "SensorReading", "World", "WorldBlock", "WorldParameters",
           "WorldState"]

BRAKE_RECORD_HZ = 1000.0  # rows of WorldBlock.brake per second (decimated from control rate)
_NO_NOISE = np.zeros((1, 2))


@dataclass(frozen=True)
class WorldParameters:
    """Everything the world needs: the physics tables of a configuration."""

    motor: MotorParameters
    inverter: InverterParameters = field(default_factory=InverterParameters)
    control: ControlParameters = field(default_factory=ControlParameters)
    ripple: RippleParameters = field(default_factory=RippleParameters)
    mechanics: MechanicsParameters = field(default_factory=MechanicsParameters)
    brake: BrakeParameters = field(default_factory=BrakeParameters)
    sensor: SensorParameters = field(default_factory=SensorParameters)

    @classmethod
    def from_config(cls, config: Any) -> WorldParameters:
        """The world of a validated ``bench.config.Config`` (which must have a ``[motor]``)."""
        if config.motor is None:
            raise ValueError("the configuration has no [motor] table")
        return cls(
            motor=config.motor, inverter=config.inverter, control=config.control,
            ripple=config.ripple, mechanics=config.mechanics, brake=config.brake,
            sensor=config.sensor,
        )

    def replace(self, **sections: Any) -> WorldParameters:
        """A copy with some sections replaced."""
        values = {name: getattr(self, name) for name in self.__dataclass_fields__}
        values.update(sections)
        return WorldParameters(**values)


@dataclass(frozen=True)
class WorldBlock:
    """Ground truth of one ``advance``: ``motor`` at control rate (the /sim/motor fields),
    ``brake`` decimated to :data:`BRAKE_RECORD_HZ` on absolute step multiples (/sim/brake)."""

    motor: dict[str, np.ndarray]
    brake: dict[str, np.ndarray]


@dataclass(frozen=True)
class WorldState:
    """Everything observable at one instant (the instruments serve from this)."""

    time_s: float
    step_count: int
    enabled: bool
    speed_reference_rad_s: float  # the commanded reference
    ramped_reference_rad_s: float  # after the drive's reference ramp
    omega_rad_s: float  # motor rotor
    load_omega_rad_s: float  # sensor shaft and brake rotor (== omega for a stiff train)
    theta_rad: float
    te_nm: float
    tm_nm: float
    torque_reference_nm: float
    i_d_a: float
    i_q_a: float
    u_d_v: float
    u_q_v: float
    dc_bus_v: float
    dc_bus_current_a: float  # inverter input power / bus voltage, mean over the last step
    dc_power_w: float
    dc_charge_c: float  # drawn from the bus since the start: a drive's integrating current ADC
    dc_energy_j: float
    shaft_power_w: float
    copper_loss_w: float
    iron_loss_w: float
    inverter_loss_w: float
    motor_temperature_c: float
    load_mode: LoadMode
    load_setpoint: float  # after the ramp (A in CURRENT, Nm in TORQUE / IDEAL_TORQUE)
    load_target: float
    brake_current_a: float
    brake_current_command_a: float
    brake_voltage_v: float
    brake_torque_nm: float
    brake_power_w: float
    brake_temperature_c: float  # the coil / rotor lump
    brake_over_temperature: bool
    water_flow_l_min: float
    water_in_c: float
    water_out_c: float


def pack_parameters(params: WorldParameters) -> np.ndarray:
    """The kernel's parameter array (layout in :mod:`sim.kernel`)."""
    m, inv, c, r = params.motor, params.inverter, params.control, params.ripple
    mech, b, sen = params.mechanics, params.brake, params.sensor
    dt = 1.0 / c.control_hz
    gains = controller_gains(m, c, mech)
    p = np.full(k.P_SIZE, math.nan)  # every slot must be set below (checked at the end)
    p[k.P_LD], p[k.P_LQ], p[k.P_R] = m.inductance_d_h, m.inductance_q_h, m.resistance_ohm
    p[k.P_POLES], p[k.P_FLUX], p[k.P_JM] = m.pole_pairs, m.flux_linkage_wb, m.inertia_kg_m2
    p[k.P_F] = m.viscous_friction_nm_s
    p[k.P_H5], p[k.P_H7] = r.flux_h5_pu, r.flux_h7_pu
    p[k.P_COG_ORDER], p[k.P_COG_AMP] = r.cogging_order, r.cogging_amplitude_nm
    p[k.P_OFFSET], p[k.P_GAIN_ERR] = r.current_offset_a, r.current_gain_error
    p[k.P_TWO_MASS] = 1.0 if mech.coupling == "two_mass" else 0.0
    p[k.P_JL], p[k.P_K] = mech.load_inertia_kg_m2, mech.coupling_stiffness_nm_rad
    p[k.P_C], p[k.P_DRAG] = mech.coupling_damping_nm_s_rad, mech.drag_torque_nm
    p[k.P_WS] = mech.friction_smoothing_rad_s
    p[k.P_DT], p[k.P_HZ] = dt, c.control_hz
    p[k.P_NSUB] = substeps_per_control_step(mech, m, dt)
    p[k.P_KP_W], p[k.P_KI_W] = gains.speed_kp, gains.speed_ki
    p[k.P_KP_D], p[k.P_KP_Q] = gains.current_kp_d, gains.current_kp_q
    p[k.P_KI_D], p[k.P_KI_Q] = gains.current_ki_d, gains.current_ki_q
    p[k.P_TLIM], p[k.P_IMAX] = gains.torque_limit_nm, gains.current_limit_a
    p[k.P_RAMP] = c.speed_ramp_rad_s2 if c.speed_ramp_rad_s2 is not None else 0.0
    p[k.P_FILT_A] = lowpass_coefficient(c.speed_filter_hz, dt)
    p[k.P_DECOUPLE] = 1.0 if c.decoupling else 0.0
    p[k.P_VLIMITED] = 1.0 if inv.kind == "limited" else 0.0
    p[k.P_MOD] = inv.modulation_index
    p[k.P_ALPHA_CU] = m.copper_temperature_coefficient_per_k
    p[k.P_R_REF_C] = m.resistance_reference_c
    w_rated = m.rated_speed_rad_s
    p[k.P_FE_KH] = m.iron_hysteresis_loss_w / w_rated
    p[k.P_FE_KE] = m.iron_eddy_loss_w / (w_rated * w_rated)
    p[k.P_FE_BETA] = m.iron_flux_exponent
    p[k.P_INV_V0], p[k.P_INV_RON] = inv.device_threshold_v, inv.device_resistance_ohm
    p[k.P_INV_KSW] = inv.switching_loss_w_per_v_a
    p[k.P_VDC_OPEN], p[k.P_R_SOURCE] = inv.dc_bus_v, inv.source_resistance_ohm
    p[k.P_B_RATED_T], p[k.P_B_RATED_I] = b.rated_torque_nm, b.rated_current_a
    p[k.P_B_ISAT], p[k.P_B_IMAX] = b.saturation_current, b.max_current
    p[k.P_B_R] = b.coil_resistance_ohm
    p[k.P_B_DECAY] = math.exp(-b.coil_resistance_ohm * dt / b.coil_inductance_h)
    w_b = 2.0 * math.pi * b.current_loop_bandwidth_hz
    p[k.P_B_VSUP] = b.supply_voltage_v
    p[k.P_B_KP], p[k.P_B_KI] = b.coil_inductance_h * w_b, b.coil_resistance_ohm * w_b
    p[k.P_B_HYST] = b.hysteresis_nm
    p[k.P_B_TL_KP], p[k.P_B_TL_KI] = b.torque_loop_kp_a_nm, b.torque_loop_ki_a_nm_s
    p[k.P_B_TL_RATIO] = b.torque_loop_hz / c.control_hz
    p[k.P_B_C], p[k.P_B_AMB_G] = b.thermal_capacity_j_k, b.ambient_loss_w_k
    p[k.P_B_AMB_T] = b.ambient_temperature_c
    p[k.P_M_C], p[k.P_M_RTH] = m.thermal_capacity_j_k, m.thermal_resistance_k_w
    p[k.P_M_AMB] = m.ambient_temperature_c
    p[k.P_S_RATIO] = sen.sample_hz / c.control_hz
    p[k.P_S_A] = lowpass_coefficient(sen.bandwidth_hz, dt)
    p[k.P_S_TNOISE], p[k.P_S_WNOISE] = sen.torque_noise_nm, sen.speed_noise_rad_s
    p[k.P_S_TRES] = sen.torque_resolution_nm
    p[k.P_S_WRES] = sen.speed_resolution_rpm * 2.0 * math.pi / 60.0
    p[k.P_S_RANGE] = sen.range_nm
    k.PARAMETERS.require_set(p)
    return p


def initial_state(params: WorldParameters) -> np.ndarray:
    """Standstill, drive disabled, brake free, everything at its ambient or inlet temperature."""
    b = params.brake
    s = np.zeros(k.S_SIZE)
    s[k.S_MODE] = float(LoadMode.FREE_RUN)
    s[k.S_TB] = b.water_inlet_c
    s[k.S_WATER_OUT] = b.water_inlet_c
    s[k.S_INLET] = b.water_inlet_c
    s[k.S_WATER_G] = water_conductance_w_k(b.water_flow_l_min, b.water_heat_transfer_w_k)
    s[k.S_WATER_MC] = water_capacity_rate_w_k(b.water_flow_l_min)
    m = params.motor
    s[k.S_TMOT] = m.ambient_temperature_c
    s[k.S_VDC] = params.inverter.dc_bus_v
    s[k.S_RCU] = m.resistance_ohm * (1.0 + m.copper_temperature_coefficient_per_k * (
        m.ambient_temperature_c - m.resistance_reference_c))
    return s


class World:
    """The simulated bench's physics, advanced by whole control steps (see module docstring)."""

    def __init__(self, params: WorldParameters, seed: int = 0) -> None:
        self.params = params
        self.seed = seed
        self.lock = threading.RLock()
        self._p = pack_parameters(params)
        self._s = initial_state(params)
        self._rng = np.random.default_rng(seed)
        self._flow_l_min = params.brake.water_flow_l_min
        self._step = 0
        self._samples = SampleBuffer()
        self._brake_every = max(1, round(params.control.control_hz / BRAKE_RECORD_HZ))

    # ---- time ---------------------------------------------------------------------------------
    @property
    def control_hz(self) -> float:
        return self.params.control.control_hz

    @property
    def dt_s(self) -> float:
        return 1.0 / self.params.control.control_hz

    @property
    def step_count(self) -> int:
        return self._step

    @property
    def time_s(self) -> float:
        return self._step / self.params.control.control_hz

    @property
    def substeps(self) -> int:
        """RK4 sub-steps per control step away from zero speed (the coupling's need)."""
        return int(self._p[k.P_NSUB])

    def steps_for(self, seconds: float) -> int:
        """Control steps in ``seconds``, rounded: events align to step boundaries."""
        return round(seconds * self.params.control.control_hz)

    # ---- commands -----------------------------------------------------------------------------
    def set_drive(self, enabled: bool, speed_reference_rad_s: float) -> None:
        """Enable (or disable: zero voltage and current, free-wheeling) the drive and set its
        speed reference; the reference ramp of ``[control]`` applies from the present speed."""
        with self.lock:
            self._s[k.S_ENABLED] = 1.0 if enabled else 0.0
            self._s[k.S_WREF] = float(speed_reference_rad_s)

    def set_load(self, mode: LoadMode, setpoint: float, ramp_rate: float | None = None) -> None:
        """Set the load controller's mode and setpoint (A for CURRENT, Nm for TORQUE and
        IDEAL_TORQUE, ignored for FREE_RUN); ``ramp_rate`` in setpoint units per second.
        A mode change starts the new setpoint's ramp from zero."""
        mode = LoadMode(mode)
        if ramp_rate is not None and not ramp_rate > 0:
            raise ValueError(f"ramp_rate must be > 0 (or None), got {ramp_rate}")
        with self.lock:
            if float(mode) != self._s[k.S_MODE]:
                self._s[k.S_LOAD_SP] = 0.0
                self._s[k.S_INT_T] = 0.0
            self._s[k.S_MODE] = float(mode)
            self._s[k.S_LOAD_TARGET] = 0.0 if mode is LoadMode.FREE_RUN else float(setpoint)
            self._s[k.S_LOAD_RAMP] = float(ramp_rate) if ramp_rate is not None else 0.0

    def set_cooling(self, flow_l_min: float | None = None, inlet_c: float | None = None) -> None:
        """Change the cooling water's flow and/or inlet temperature (e.g. a pump failure)."""
        with self.lock:
            if flow_l_min is not None:
                if flow_l_min < 0:
                    raise ValueError(f"flow_l_min must be >= 0, got {flow_l_min}")
                self._flow_l_min = float(flow_l_min)
                ua = self.params.brake.water_heat_transfer_w_k
                self._s[k.S_WATER_G] = water_conductance_w_k(flow_l_min, ua)
                self._s[k.S_WATER_MC] = water_capacity_rate_w_k(flow_l_min)
            if inlet_c is not None:
                self._s[k.S_INLET] = float(inlet_c)

    # ---- running ------------------------------------------------------------------------------
    def advance(self, n_steps: int) -> WorldBlock:
        """Advance ``n_steps`` control steps; the ground truth of every step."""
        step0, n, motor_out, brake_out = self._advance(n_steps)
        steps = np.arange(step0 + 1, step0 + n + 1)
        keep = steps % self._brake_every == 0
        motor = {name: motor_out[:, i] for i, name in enumerate(k.MOTOR_COLUMNS)}
        brake = {name: brake_out[keep, i] for i, name in enumerate(k.BRAKE_COLUMNS)}
        return WorldBlock(motor=motor, brake=brake)

    def advance_only(self, n_steps: int) -> None:
        """:meth:`advance` without its ground truth (a served bench records none): the same
        steps, samples and noise."""
        self._advance(n_steps)

    def _advance(self, n_steps: int) -> tuple[int, int, np.ndarray, np.ndarray]:
        """The steps of :meth:`advance`: (first step, steps, motor and brake outputs)."""
        n = int(n_steps)
        if n < 0:
            raise ValueError(f"n_steps must be >= 0, got {n_steps}")
        with self.lock:
            step0 = self._step
            ratio = float(self._p[k.P_S_RATIO])
            due = samples_done(step0 + n, ratio) - samples_done(step0, ratio)
            noise = self._rng.standard_normal((due, 2)) if due > 0 else _NO_NOISE
            motor_out, brake_out = k.empty_outputs(n)
            sample_out = np.empty((max(due, 1), len(k.SAMPLE_COLUMNS)))
            used = k.advance_steps(self._p, self._s, step0, n, noise, motor_out, brake_out,
                                   sample_out)
            if used != due:  # the two schedules are one formula; a mismatch is a bug
                raise RuntimeError(f"sensor schedule mismatch: {used} != {due}")
            if due:
                self._samples.extend(sample_out[:due, 0], sample_out[:due, 1])
            self._step = step0 + n
        return step0, n, motor_out, brake_out

    def sensor_samples(self, count: int) -> SampleWindow:
        """The sensor's newest ``count`` internal samples, newest first, with their index."""
        with self.lock:
            return self._samples.newest(count)

    def sensor(self) -> SensorReading:
        """The torque/speed sensor's latest internal sample."""
        with self.lock:
            s = self._s
            torque, speed = float(s[k.S_SR_T]), float(s[k.S_SR_W])
            return SensorReading(torque, speed, torque * speed, float(s[k.S_SR_TIME]))

    def snapshot(self) -> WorldState:
        """The present state (see :class:`WorldState`)."""
        with self.lock:
            s = self._s.tolist()  # Python floats, one call (not one float() per field)
            b = self.params.brake
            dc_bus = s[k.S_VDC]
            return WorldState(
                time_s=self.time_s,
                step_count=self._step,
                enabled=bool(s[k.S_ENABLED]),
                speed_reference_rad_s=s[k.S_WREF],
                ramped_reference_rad_s=s[k.S_WREF_R],
                omega_rad_s=s[k.S_WM],
                load_omega_rad_s=s[k.S_WL],
                theta_rad=s[k.S_THM],
                te_nm=s[k.S_TE],
                tm_nm=s[k.S_TM],
                torque_reference_nm=s[k.S_TREF],
                i_d_a=s[k.S_ID],
                i_q_a=s[k.S_IQ],
                u_d_v=s[k.S_UAPP_D],
                u_q_v=s[k.S_UAPP_Q],
                dc_bus_v=dc_bus,
                dc_bus_current_a=s[k.S_PDC] / dc_bus,
                dc_power_w=s[k.S_PDC],
                dc_charge_c=s[k.S_QDC],
                dc_energy_j=s[k.S_EDC],
                shaft_power_w=s[k.S_PSHAFT],
                copper_loss_w=s[k.S_PCU],
                iron_loss_w=s[k.S_PFE],
                inverter_loss_w=s[k.S_PINV],
                motor_temperature_c=s[k.S_TMOT],
                load_mode=LoadMode(int(s[k.S_MODE])),
                load_setpoint=s[k.S_LOAD_SP],
                load_target=s[k.S_LOAD_TARGET],
                brake_current_a=s[k.S_IB],
                brake_current_command_a=s[k.S_IB_CMD],
                brake_voltage_v=s[k.S_VB],
                brake_torque_nm=s[k.S_TBRAKE],
                brake_power_w=s[k.S_PBRAKE],
                brake_temperature_c=s[k.S_TB],
                brake_over_temperature=bool(s[k.S_TB] > b.max_temperature_c),
                water_flow_l_min=self._flow_l_min,
                water_in_c=s[k.S_INLET],
                water_out_c=s[k.S_WATER_OUT],
            )
