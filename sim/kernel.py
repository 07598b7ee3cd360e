"""The compiled inner loop of the world: one call advances every model by ``n`` control steps.

All state lives in one float64 array and all parameters in another (the layouts below), so
the loop is a single numba function with no Python in it. Per control step, in order:

1. the drive samples (currents through its sensors, encoder angle and speed) and computes the
   voltage it will apply *next* step (one sample of computational delay);
2. the load controller ramps its setpoint, runs its torque loop (at its own rate) and its
   coil-current loop; the brake's torque follows the coil current through the static curve
   and the hysteresis;
3. the plant (currents, rotor, coupling, load side) is integrated by RK4 sub-steps with the
   voltage and the brake torque held over the step;
   The powers (terminal, copper, iron, friction, shaft, inverter: ``sim.losses``) are
   integrated by the same RK4 stages, so each row's powers are the step's means and the
   energies balance to the integrator's error (docs/losses.md);
4. thermal models, the sensor's bandwidth filter and its sampling, the next step's bus voltage
   and winding resistance, and the outputs.
Row ``k`` of the outputs is the state at the end of step ``k``; its voltage is the one held
during that step.

Layouts (:class:`sim.layout.Layout`): each slot is one line, ``S_NAME = STATE("what, unit")``
or ``P_NAME = PARAMETERS(...)``, numbered in the order of the lines; ``S_SIZE`` and ``P_SIZE``
follow. The indices are ``int`` globals, so numba compiles them to constants.

- To add a state: add one ``S_... = STATE(...)`` line in its group below and use it here; set
  its start value in :func:`sim.world.initial_state` if it is not 0, and read it out in
  ``World.snapshot`` if it is visible. Nothing else is renumbered.
- To add a parameter: add one ``P_... = PARAMETERS(...)`` line and fill it in
  :func:`sim.world.pack_parameters`; a slot left unset is NaN and the world refuses it,
  naming the slot.
- A new module the kernel calls goes into ``sim.jit.PHYSICS_MODULES``: the compile cache is
  stamped with their sources (``sim.layout`` included), so it notices any layout change.
"""

from __future__ import annotations

import math

import numpy as np

from sim.brake import coil_step, current_for_torque, hysteresis_play, static_torque
from sim.foc import current_pi, current_references, ramp_toward, speed_pi
from sim.jit import physics_jit
from sim.layout import Layout
from sim.load_controller import coil_current_pi, torque_loop
from sim.losses import bus_voltage, inverter_loss, iron_loss_torque, winding_resistance
from sim.mechanics import coupling_torque, load_side_torque, stiff_acceleration
from sim.pmsm import cogging_torque, current_derivatives, electromagnetic_torque, flux_coefficients
from sim.ripple import measured_dq_currents
from sim.sensor import quantise
from sim.thermal import brake_thermal_step, motor_thermal_step

# ---- parameter layout: one slot per line, in order (see the module docstring) ---------------
PARAMETERS = Layout("parameter")
# motor (sim.pmsm)
P_LD = PARAMETERS("d-axis inductance, H")
P_LQ = PARAMETERS("q-axis inductance, H")
P_R = PARAMETERS("phase resistance, ohm")
P_POLES = PARAMETERS("pole pairs")
P_FLUX = PARAMETERS("magnet flux linkage, Wb")
P_JM = PARAMETERS("rotor inertia, kg m^2")
P_F = PARAMETERS("viscous friction, Nm s/rad")
# losses (sim.losses)
P_ALPHA_CU = PARAMETERS("copper temperature coefficient, 1/K")
P_R_REF_C = PARAMETERS("temperature at which P_R is stated, degC")
P_FE_KH = PARAMETERS("iron hysteresis loss torque at magnet flux, Nm")
P_FE_KE = PARAMETERS("iron eddy loss torque per rad/s at magnet flux, Nm s/rad")
P_FE_BETA = PARAMETERS("Steinmetz exponent of the hysteresis term")
P_INV_V0 = PARAMETERS("inverter device threshold voltage, V")
P_INV_RON = PARAMETERS("inverter device on-resistance, ohm")
P_INV_KSW = PARAMETERS("inverter switching loss per V of bus and A of peak current, W/(V A)")
P_VDC_OPEN = PARAMETERS("DC source open-circuit voltage, V")
P_R_SOURCE = PARAMETERS("DC source resistance, ohm")
P_VLIMITED = PARAMETERS("1 when the phase voltage is limited by the DC bus, else 0")
P_MOD = PARAMETERS("modulation index (peak phase voltage = index * V_dc / sqrt(3))")
# ripple sources (sim.pmsm, sim.ripple)
P_H5 = PARAMETERS("5th flux harmonic, pu")
P_H7 = PARAMETERS("7th flux harmonic, pu")
P_COG_ORDER = PARAMETERS("cogging periods per mechanical revolution")
P_COG_AMP = PARAMETERS("cogging amplitude, Nm")
P_OFFSET = PARAMETERS("current-sensor offset, A")
P_GAIN_ERR = PARAMETERS("current-sensor gain error, pu")
# mechanics (sim.mechanics)
P_TWO_MASS = PARAMETERS("1 for the two-mass coupling, 0 for the stiff shaft")
P_JL = PARAMETERS("load-side inertia, kg m^2")
P_K = PARAMETERS("coupling stiffness, Nm/rad")
P_C = PARAMETERS("coupling damping, Nm s/rad")
P_DRAG = PARAMETERS("load-side drag (Coulomb), Nm")
P_WS = PARAMETERS("friction smoothing speed, rad/s")
# timing
P_DT = PARAMETERS("control period, s")
P_NSUB = PARAMETERS("RK4 sub-steps per control step (base)")
# drive control (sim.foc)
P_KP_W = PARAMETERS("speed PI kp, Nm s/rad")
P_KI_W = PARAMETERS("speed PI ki, Nm/rad")
P_KP_D = PARAMETERS("d current PI kp, V/A")
P_KP_Q = PARAMETERS("q current PI kp, V/A")
P_KI_D = PARAMETERS("d current PI ki, V/(A s)")
P_KI_Q = PARAMETERS("q current PI ki, V/(A s)")
P_TLIM = PARAMETERS("torque limit, Nm")
P_IMAX = PARAMETERS("current limit, A")
P_RAMP = PARAMETERS("speed-reference ramp, rad/s^2 (0: none)")
P_FILT_A = PARAMETERS("speed-filter coefficient per step")
P_DECOUPLE = PARAMETERS("1 with dq decoupling feed-forward, else 0")
# brake and load controller (sim.brake, sim.load_controller)
P_B_RATED_T = PARAMETERS("brake rated torque, Nm")
P_B_RATED_I = PARAMETERS("brake rated current, A")
P_B_ISAT = PARAMETERS("brake saturation current, A")
P_B_IMAX = PARAMETERS("brake maximum current, A")
P_B_R = PARAMETERS("coil resistance, ohm")
P_B_DECAY = PARAMETERS("coil current decay per step, exp(-R dt / L)")
P_B_VSUP = PARAMETERS("coil supply voltage, V")
P_B_KP = PARAMETERS("coil current PI kp, V/A")
P_B_KI = PARAMETERS("coil current PI ki, V/(A s)")
P_B_HYST = PARAMETERS("brake hysteresis, Nm")
P_B_TL_KP = PARAMETERS("torque loop kp, A/Nm")
P_B_TL_KI = PARAMETERS("torque loop ki, A/(Nm s)")
P_B_TL_RATIO = PARAMETERS("torque-loop rate / control rate")
# thermal (sim.thermal)
P_B_C = PARAMETERS("brake thermal capacity, J/K")
P_B_AMB_G = PARAMETERS("brake loss to ambient, W/K")
P_B_AMB_T = PARAMETERS("brake ambient temperature, degC")
P_M_C = PARAMETERS("motor thermal capacity, J/K")
P_M_RTH = PARAMETERS("motor thermal resistance to ambient, K/W")
P_M_AMB = PARAMETERS("motor ambient temperature, degC")
# torque/speed sensor (sim.sensor)
P_S_RATIO = PARAMETERS("sensor sample rate / control rate")
P_S_A = PARAMETERS("sensor bandwidth filter coefficient per step")
P_S_TNOISE = PARAMETERS("sensor torque noise (1 sigma), Nm")
P_S_WNOISE = PARAMETERS("sensor speed noise (1 sigma), rad/s")
P_S_TRES = PARAMETERS("sensor torque resolution, Nm")
P_S_WRES = PARAMETERS("sensor speed resolution, rad/s")
P_S_RANGE = PARAMETERS("sensor torque range, Nm")
P_HZ = PARAMETERS("control rate, Hz")
P_SIZE = PARAMETERS.size

# ---- state layout: one slot per line, in order (see the module docstring) -------------------
STATE = Layout("state")
# plant (integrated by RK4)
S_ID = STATE("d current, A")
S_IQ = STATE("q current, A")
S_WM = STATE("motor speed, rad/s")
S_THM = STATE("rotor angle (mechanical), rad")
S_WL = STATE("load-side speed, rad/s")
S_TW = STATE("coupling twist, rad")
# drive
S_ENABLED = STATE("drive enabled, 1 or 0")
S_WREF = STATE("speed reference, rad/s")
S_WREF_R = STATE("speed reference after the ramp, rad/s")
S_WF = STATE("filtered measured speed, rad/s")
S_INT_W = STATE("speed PI integrator, Nm")
S_INT_D = STATE("d current PI integrator, V")
S_INT_Q = STATE("q current PI integrator, V")
S_UCMD_D = STATE("d voltage command for the next step, V")
S_UCMD_Q = STATE("q voltage command for the next step, V")
S_UAPP_D = STATE("d voltage applied during this step, V")
S_UAPP_Q = STATE("q voltage applied during this step, V")
S_ID_REF = STATE("d current reference, A")
S_IQ_REF = STATE("q current reference, A")
S_TREF = STATE("torque reference, Nm")
# load controller
S_MODE = STATE("load mode (a LoadMode value)")
S_LOAD_TARGET = STATE("load target, A or Nm")
S_LOAD_RAMP = STATE("load ramp rate, per s (0: none)")
S_LOAD_SP = STATE("load setpoint after the ramp, A or Nm")
# brake
S_IB = STATE("coil current, A")
S_VB = STATE("coil voltage, V")
S_INT_B = STATE("coil current PI integrator, V")
S_IB_CMD = STATE("coil current command, A")
S_THYST = STATE("brake torque after the hysteresis play, Nm")
S_INT_T = STATE("torque loop integrator, A")
# thermal and cooling water
S_TB = STATE("brake temperature, degC")
S_WATER_OUT = STATE("water outlet temperature, degC")
S_WATER_G = STATE("water-side conductance, W/K")
S_WATER_MC = STATE("water capacity rate, W/K")
S_INLET = STATE("water inlet temperature, degC")
S_TMOT = STATE("motor temperature, degC")
# torque/speed sensor
S_SF_T = STATE("sensor-filtered torque, Nm")
S_SF_W = STATE("sensor-filtered speed, rad/s")
S_SR_T = STATE("last sampled torque, Nm")
S_SR_W = STATE("last sampled speed, rad/s")
S_SR_TIME = STATE("time of the last sample, s")
# outputs of the last step
S_TE = STATE("air-gap torque, Nm")
S_TM = STATE("shaft torque, Nm")
S_PBRAKE = STATE("brake slip power, W")
S_TBRAKE = STATE("brake torque, Nm")
S_PCU = STATE("copper loss, W (mean over the step, as the powers below)")
S_PEL = STATE("motor terminal power, W")
S_PFE = STATE("iron loss, W")
S_PFRIC = STATE("motor friction loss, W")
S_PINV = STATE("inverter loss, W")
S_PDC = STATE("inverter input (DC bus) power, W")
S_PSHAFT = STATE("shaft power, W")
S_VDC = STATE("DC bus voltage, V")
S_RCU = STATE("phase resistance at the winding temperature, ohm")
S_QDC = STATE("charge drawn from the DC bus since the start, C")
S_EDC = STATE("energy drawn from the DC bus since the start, J")
S_SIZE = STATE.size

MOTOR_COLUMNS = ("t_s", "theta_rad", "omega_rad_s", "i_d_a", "i_q_a", "u_d_v", "u_q_v",
                 "te_nm", "tm_nm", "p_dc_w", "p_terminal_w", "p_shaft_w", "p_copper_w",
                 "p_iron_w", "p_friction_w", "p_inverter_w")
BRAKE_COLUMNS = ("t_s", "current_a", "torque_nm", "coil_temperature_c", "water_out_c")
SAMPLE_COLUMNS = ("torque_nm", "speed_rad_s")  # one row per sensor sample (its time: its index)

_MODE_FREE_RUN, _MODE_CURRENT, _MODE_TORQUE, _MODE_IDEAL = 0.0, 1.0, 2.0, 3.0


@physics_jit
def _plant_derivatives(p, enabled, i_d, i_q, w_m, th_m, w_l, twist, u_d, u_q, coulomb, ideal, r):
    """Right-hand sides of the plant, with the air-gap torque, the shaft torque and the iron
    loss torque (``r``: the phase resistance of this step)."""
    poles = p[P_POLES]
    theta_e = poles * th_m
    omega_e = poles * w_m
    k_d, k_q = flux_coefficients(theta_e, p[P_FLUX], p[P_H5], p[P_H7])
    if enabled:
        di_d, di_q = current_derivatives(
            i_d, i_q, u_d, u_q, omega_e, k_d, k_q, p[P_LD], p[P_LQ], r
        )
        te = electromagnetic_torque(i_d, i_q, k_d, k_q, p[P_LD], p[P_LQ], poles)
    else:
        di_d = 0.0
        di_q = 0.0
        te = 0.0
    te += cogging_torque(th_m, p[P_COG_ORDER], p[P_COG_AMP])
    t_fe = iron_loss_torque(i_d, i_q, w_m, p[P_FLUX], p[P_LD], p[P_LQ], p[P_FE_KH], p[P_FE_KE],
                            p[P_FE_BETA], p[P_WS])
    if p[P_TWO_MASS] > 0.0:
        tm = coupling_torque(twist, w_m - w_l, p[P_K], p[P_C])
        dw_m = (te - t_fe - p[P_F] * w_m - tm) / p[P_JM]
        dw_l = (tm - load_side_torque(w_l, coulomb, ideal, p[P_WS])) / p[P_JL]
        dtwist = w_m - w_l
    else:
        load = load_side_torque(w_m, coulomb, ideal, p[P_WS])
        dw_m = stiff_acceleration(te - t_fe, w_m, load, p[P_F], p[P_JM] + p[P_JL])
        tm = load + p[P_JL] * dw_m
        dw_l = dw_m
        dtwist = 0.0
    return di_d, di_q, dw_m, w_m, dw_l, dtwist, te, tm, t_fe


@physics_jit
def _powers(p, enabled, i_d, i_q, w_m, u_d, u_q, r, v_dc, tm, t_fe):
    """The instantaneous powers of one RK4 stage (W): motor terminals, copper, iron, friction,
    shaft, inverter."""
    if not enabled:
        return 0.0, 0.0, t_fe * w_m, p[P_F] * w_m * w_m, tm * w_m, 0.0
    p_inv = inverter_loss(i_d, i_q, v_dc, p[P_INV_V0], p[P_INV_RON], p[P_INV_KSW])
    return (1.5 * (u_d * i_d + u_q * i_q), 1.5 * r * (i_d * i_d + i_q * i_q), t_fe * w_m,
            p[P_F] * w_m * w_m, tm * w_m, p_inv)


@physics_jit
def _rk4(p, enabled, x0, x1, x2, x3, x4, x5, u_d, u_q, coulomb, ideal, r, v_dc, h):
    """One RK4 sub-step of the plant with the energies of its powers integrated by the same
    stages: returns the new state and (terminal, copper, iron, friction, shaft, inverter) J."""
    a0, a1, a2, a3, a4, a5, _te, tm, tfe = _plant_derivatives(
        p, enabled, x0, x1, x2, x3, x4, x5, u_d, u_q, coulomb, ideal, r)
    pa = _powers(p, enabled, x0, x1, x2, u_d, u_q, r, v_dc, tm, tfe)
    y0, y1, y2 = x0 + 0.5 * h * a0, x1 + 0.5 * h * a1, x2 + 0.5 * h * a2
    b0, b1, b2, b3, b4, b5, _te, tm, tfe = _plant_derivatives(
        p, enabled, y0, y1, y2, x3 + 0.5 * h * a3, x4 + 0.5 * h * a4, x5 + 0.5 * h * a5,
        u_d, u_q, coulomb, ideal, r)
    pb = _powers(p, enabled, y0, y1, y2, u_d, u_q, r, v_dc, tm, tfe)
    y0, y1, y2 = x0 + 0.5 * h * b0, x1 + 0.5 * h * b1, x2 + 0.5 * h * b2
    c0, c1, c2, c3, c4, c5, _te, tm, tfe = _plant_derivatives(
        p, enabled, y0, y1, y2, x3 + 0.5 * h * b3, x4 + 0.5 * h * b4, x5 + 0.5 * h * b5,
        u_d, u_q, coulomb, ideal, r)
    pc = _powers(p, enabled, y0, y1, y2, u_d, u_q, r, v_dc, tm, tfe)
    y0, y1, y2 = x0 + h * c0, x1 + h * c1, x2 + h * c2
    d0, d1, d2, d3, d4, d5, _te, tm, tfe = _plant_derivatives(
        p, enabled, y0, y1, y2, x3 + h * c3, x4 + h * c4, x5 + h * c5, u_d, u_q, coulomb, ideal,
        r)
    pd = _powers(p, enabled, y0, y1, y2, u_d, u_q, r, v_dc, tm, tfe)
    w = h / 6.0
    return (
        x0 + w * (a0 + 2.0 * b0 + 2.0 * c0 + d0),
        x1 + w * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
        x2 + w * (a2 + 2.0 * b2 + 2.0 * c2 + d2),
        x3 + w * (a3 + 2.0 * b3 + 2.0 * c3 + d3),
        x4 + w * (a4 + 2.0 * b4 + 2.0 * c4 + d4),
        x5 + w * (a5 + 2.0 * b5 + 2.0 * c5 + d5),
        w * (pa[0] + 2.0 * pb[0] + 2.0 * pc[0] + pd[0]),
        w * (pa[1] + 2.0 * pb[1] + 2.0 * pc[1] + pd[1]),
        w * (pa[2] + 2.0 * pb[2] + 2.0 * pc[2] + pd[2]),
        w * (pa[3] + 2.0 * pb[3] + 2.0 * pc[3] + pd[3]),
        w * (pa[4] + 2.0 * pb[4] + 2.0 * pc[4] + pd[4]),
        w * (pa[5] + 2.0 * pb[5] + 2.0 * pc[5] + pd[5]),
    )


@physics_jit
def _substeps(base, coulomb, ideal, omega_load, te, torque_limit, smoothing, j_side, dt):
    """Sub-steps for this step: the coupling's ``base``, more while the load side may pass
    through zero speed, where the smooth Coulomb sign is stiff (RK4 needs rate * h < 2)."""
    if coulomb == 0.0:
        return base
    reach = abs(omega_load) - dt * (abs(te) + torque_limit + coulomb + abs(ideal)) / j_side
    if reach > 4.0 * smoothing:
        return base
    need = math.ceil(dt * coulomb / (smoothing * j_side) / 2.0)
    return max(base, need)


@physics_jit
def _voltage_limit(p, s):
    """The largest peak phase voltage the bridge can make from the present DC bus (V)."""
    if p[P_VLIMITED] > 0.0:
        return p[P_MOD] * s[S_VDC] / math.sqrt(3.0)
    return math.inf


@physics_jit
def _control(p, s, dt):
    """The drive's sampled control law: sets the voltage command for the next step."""
    w_meas = s[S_WM]
    s[S_WF] += p[P_FILT_A] * (w_meas - s[S_WF])
    if s[S_ENABLED] == 0.0:
        s[S_UCMD_D] = 0.0
        s[S_UCMD_Q] = 0.0
        s[S_INT_W] = 0.0
        s[S_INT_D] = 0.0
        s[S_INT_Q] = 0.0
        s[S_WREF_R] = s[S_WF]
        s[S_ID_REF] = 0.0
        s[S_IQ_REF] = 0.0
        s[S_TREF] = 0.0
        return
    poles = p[P_POLES]
    theta_e = poles * s[S_THM]
    i_d_m, i_q_m = measured_dq_currents(s[S_ID], s[S_IQ], theta_e, p[P_OFFSET], p[P_GAIN_ERR])
    s[S_WREF_R] = ramp_toward(s[S_WREF_R], s[S_WREF], p[P_RAMP] * dt)
    torque_ref, s[S_INT_W] = speed_pi(
        s[S_WREF_R] - s[S_WF], s[S_INT_W], p[P_KP_W], p[P_KI_W], dt, p[P_TLIM]
    )
    i_d_ref, i_q_ref = current_references(
        torque_ref, p[P_FLUX], p[P_LD], p[P_LQ], poles, p[P_IMAX]
    )
    omega_e = poles * s[S_WF]
    ff_d = 0.0
    ff_q = 0.0
    if p[P_DECOUPLE] > 0.0:
        ff_d = -omega_e * p[P_LQ] * i_q_m
        ff_q = omega_e * (p[P_LD] * i_d_m + p[P_FLUX])
    u_d, u_q, s[S_INT_D], s[S_INT_Q] = current_pi(
        i_d_ref - i_d_m, i_q_ref - i_q_m, s[S_INT_D], s[S_INT_Q], ff_d, ff_q,
        p[P_KP_D], p[P_KP_Q], p[P_KI_D], p[P_KI_Q], dt, _voltage_limit(p, s),
    )
    s[S_UCMD_D] = u_d
    s[S_UCMD_Q] = u_q
    s[S_ID_REF] = i_d_ref
    s[S_IQ_REF] = i_q_ref
    s[S_TREF] = torque_ref


@physics_jit
def _load_controller(p, s, dt, torque_loop_due):
    """Setpoint ramp, torque loop, coil-current loop and coil; returns the brake torque (Nm)
    before the slip-speed factor."""
    s[S_LOAD_SP] = ramp_toward(s[S_LOAD_SP], s[S_LOAD_TARGET], s[S_LOAD_RAMP] * dt)
    mode = s[S_MODE]
    if mode == _MODE_CURRENT:
        s[S_IB_CMD] = min(max(s[S_LOAD_SP], 0.0), p[P_B_IMAX])
    elif mode == _MODE_TORQUE:
        if torque_loop_due:
            ff = current_for_torque(
                s[S_LOAD_SP], p[P_B_RATED_T], p[P_B_RATED_I], p[P_B_ISAT], p[P_B_IMAX]
            )
            period = dt / p[P_B_TL_RATIO] if p[P_B_TL_RATIO] < 1.0 else dt
            s[S_IB_CMD], s[S_INT_T] = torque_loop(
                s[S_LOAD_SP], s[S_SR_T], ff, s[S_INT_T], p[P_B_TL_KP], p[P_B_TL_KI], period,
                p[P_B_IMAX],
            )
    else:
        s[S_IB_CMD] = 0.0
        s[S_INT_T] = 0.0
    s[S_VB], s[S_INT_B] = coil_current_pi(
        s[S_IB_CMD], s[S_IB], s[S_INT_B], p[P_B_KP], p[P_B_KI], dt, p[P_B_VSUP]
    )
    s[S_IB] = coil_step(s[S_IB], s[S_VB], p[P_B_R], p[P_B_DECAY])
    t_static = static_torque(s[S_IB], p[P_B_RATED_T], p[P_B_RATED_I], p[P_B_ISAT])
    s[S_THYST] = hysteresis_play(s[S_THYST], t_static, p[P_B_HYST])
    return max(s[S_THYST], 0.0)


@physics_jit
def advance_steps(p, s, step0, n, noise, motor_out, brake_out, sample_out):
    """Advance the world ``n`` control steps from ``step0``; fills ``motor_out`` (n x 16),
    ``brake_out`` (n x 5) and ``sample_out`` (one row per sensor sample due: torque,
    speed). ``noise`` holds two standard normals per sensor sample due."""
    dt = p[P_DT]
    base_sub = int(p[P_NSUB])
    j_side = p[P_JL] if p[P_TWO_MASS] > 0.0 else p[P_JM] + p[P_JL]
    noise_i = 0
    for j in range(n):
        k = step0 + j + 1  # the step that ends now
        t_end = k / p[P_HZ]
        _control(p, s, dt)
        due_tl = math.floor(k * p[P_B_TL_RATIO] + 1e-9) > math.floor(
            (k - 1) * p[P_B_TL_RATIO] + 1e-9
        )
        brake_nm = _load_controller(p, s, dt, due_tl)
        ideal = s[S_LOAD_SP] if s[S_MODE] == _MODE_IDEAL else 0.0
        coulomb = p[P_DRAG] + brake_nm
        enabled = s[S_ENABLED] != 0.0
        u_d = s[S_UAPP_D] if enabled else 0.0
        u_q = s[S_UAPP_Q] if enabled else 0.0
        x0, x1, x2, x3, x4, x5 = s[S_ID], s[S_IQ], s[S_WM], s[S_THM], s[S_WL], s[S_TW]
        if not enabled:
            x0 = 0.0
            x1 = 0.0
        n_sub = _substeps(base_sub, coulomb, ideal, x4, s[S_TE], p[P_TLIM], p[P_WS], j_side, dt)
        h = dt / n_sub
        r = s[S_RCU]
        v_dc = s[S_VDC]
        e_term = e_cu = e_fe = e_fric = e_shaft = e_inv = 0.0
        for _ in range(n_sub):
            x0, x1, x2, x3, x4, x5, q0, q1, q2, q3, q4, q5 = _rk4(
                p, enabled, x0, x1, x2, x3, x4, x5, u_d, u_q, coulomb, ideal, r, v_dc, h)
            e_term += q0
            e_cu += q1
            e_fe += q2
            e_fric += q3
            e_shaft += q4
            e_inv += q5
        _a0, _a1, _a2, _a3, _a4, _a5, te, tm, _tfe = _plant_derivatives(
            p, enabled, x0, x1, x2, x3, x4, x5, u_d, u_q, coulomb, ideal, r)
        s[S_ID], s[S_IQ], s[S_WM], s[S_THM], s[S_WL], s[S_TW] = x0, x1, x2, x3, x4, x5
        s[S_TE] = te
        s[S_TM] = tm
        # the step's mean powers (its energies over dt), brake slip power; heat
        s[S_PEL] = e_term / dt
        s[S_PCU] = e_cu / dt
        s[S_PFE] = e_fe / dt
        s[S_PFRIC] = e_fric / dt
        s[S_PSHAFT] = e_shaft / dt
        s[S_PINV] = e_inv / dt
        s[S_PDC] = s[S_PEL] + s[S_PINV]
        s[S_QDC] += s[S_PDC] / v_dc * dt
        s[S_EDC] += s[S_PDC] * dt
        t_brake = brake_nm * math.tanh(x4 / p[P_WS])
        s[S_TBRAKE] = t_brake
        s[S_PBRAKE] = t_brake * x4
        s[S_TMOT] = motor_thermal_step(
            s[S_TMOT], s[S_PCU] + s[S_PFE], p[P_M_AMB], p[P_M_RTH], p[P_M_C], dt
        )
        s[S_TB], s[S_WATER_OUT] = brake_thermal_step(
            s[S_TB], s[S_PBRAKE], s[S_INLET], p[P_B_AMB_T], s[S_WATER_G], s[S_WATER_MC],
            p[P_B_AMB_G], p[P_B_C], dt,
        )
        # sensor: bandwidth, then a sample when one is due
        s[S_SF_T] += p[P_S_A] * (tm - s[S_SF_T])
        s[S_SF_W] += p[P_S_A] * (x4 - s[S_SF_W])
        if math.floor(k * p[P_S_RATIO] + 1e-9) > math.floor((k - 1) * p[P_S_RATIO] + 1e-9):
            torque = s[S_SF_T] + p[P_S_TNOISE] * noise[noise_i, 0]
            speed = s[S_SF_W] + p[P_S_WNOISE] * noise[noise_i, 1]
            s[S_SR_T] = quantise(torque, p[P_S_TRES], p[P_S_RANGE])
            s[S_SR_W] = quantise(speed, p[P_S_WRES], 1.0e9)
            s[S_SR_TIME] = t_end
            sample_out[noise_i, 0] = s[S_SR_T]
            sample_out[noise_i, 1] = s[S_SR_W]
            noise_i += 1
        motor_out[j, 0] = t_end
        motor_out[j, 1] = x3
        motor_out[j, 2] = x2
        motor_out[j, 3] = x0
        motor_out[j, 4] = x1
        motor_out[j, 5] = u_d
        motor_out[j, 6] = u_q
        motor_out[j, 7] = te
        motor_out[j, 8] = tm
        motor_out[j, 9] = s[S_PDC]
        motor_out[j, 10] = s[S_PEL]
        motor_out[j, 11] = s[S_PSHAFT]
        motor_out[j, 12] = s[S_PCU]
        motor_out[j, 13] = s[S_PFE]
        motor_out[j, 14] = s[S_PFRIC]
        motor_out[j, 15] = s[S_PINV]
        brake_out[j, 0] = t_end
        brake_out[j, 1] = s[S_IB]
        brake_out[j, 2] = t_brake
        brake_out[j, 3] = s[S_TB]
        brake_out[j, 4] = s[S_WATER_OUT]
        s[S_UAPP_D] = s[S_UCMD_D] if enabled else 0.0
        s[S_UAPP_Q] = s[S_UCMD_Q] if enabled else 0.0
        # the next step's bus voltage (from this step's power) and winding resistance
        s[S_VDC] = bus_voltage(p[P_VDC_OPEN], p[P_R_SOURCE], s[S_PDC])
        s[S_RCU] = winding_resistance(p[P_R], p[P_ALPHA_CU], s[S_TMOT], p[P_R_REF_C])
    return noise_i


def empty_outputs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Output buffers for :func:`advance_steps`."""
    return np.empty((n, len(MOTOR_COLUMNS))), np.empty((n, len(BRAKE_COLUMNS)))
