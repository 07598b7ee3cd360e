"""Identify the motor, the shaft and the brake from recorded runs (docs/fit.md).

The shaft train is the simulated bench's and a stiff bench's: ``J_m w' = Te - F w - Ts`` on the
rotor side, ``Ts = D sgn(w) + T_brake(i) + J_l w'`` at the sensor (``D`` the Coulomb drag,
``F`` the viscous friction, ``Te = 1.5 p lambda i_q`` with ``i_d = 0``).

* ``coast-down``: before the release ``Ts = D`` (the brake never energised); after it
  ``Te = 0`` and ``w' = -(F w + D) / J``: the exact exponential fitted to the sensor's samples
  gives ``F / J`` and ``D / J``, so ``J = J_m + J_l`` and ``F``; the rotor's share from
  ``-Ts - F w = J_m w'``.
* ``brake-map``: at constant speed ``1.5 p lambda i_q = Ts + F w``: ``lambda`` from the slope;
  the brake torque ``Ts - D`` against the measured coil current, through a play operator
  (hysteresis) on ``T_r tanh(i / i_sat) / tanh(i_r / i_sat)``: ``T_r``, ``i_sat``, ``h``.
* ``step-load`` (any run with a loaded steady window): the ripple orders, fitted as sines at
  every mechanical order up to 0.9 x the samples' Nyquist, on the air-gap torque that
  ``bench replay --torque sensor`` reconstructs (shaft share and sensor bandwidth corrected).
* ``R_s``, ``L_d``, ``L_q``: the sensitivity of every recorded signal to them (``rank``).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import curve_fit

from bench.errors import InputFileError
from bench.fit.estimate import Estimate, FloatArray, least_squares, ratio_stderr
from bench.fit.losses import fit_losses
from bench.fit.orders import fit_orders, order_row
from bench.instruments import (
    DRIVE_POWER_SCHEMA,
    LOAD_CONTROLLER_SCHEMA,
    MOTOR_SCHEMA,
    SENSOR_SCHEMA,
)
from bench.recording import Recording, read_recording
from bench.recording.topics import (
    CONTROL,
    SENSOR_SAMPLES,
    WINDOWS,
)
from bench.replay.torque import MEASURED, recorded_torque
from sim.vibration import torque_ripple

SENSOR = SENSOR_SCHEMA.topic
MOTOR = MOTOR_SCHEMA.topic
LOAD_CONTROLLER = LOAD_CONTROLLER_SCHEMA.topic
DRIVE_POWER = DRIVE_POWER_SCHEMA.topic
COAST_SKIP_S = 0.02  # after the release: the sensor's filter and the currents settle
COAST_MIN_SPEED = 0.1  # fraction of the release speed: below, Coulomb's smooth sign fades
RIPPLE_SIGNIFICANCE = 6.0  # an order is present when its amplitude is this many stderrs
RIPPLE_MIN_NM = 0.02
# what the fit reads (not the ground truth /sim/*: a map's 10 kHz /sim/motor costs seconds)
FIT_TOPICS = (SENSOR, SENSOR_SAMPLES, MOTOR, LOAD_CONTROLLER, CONTROL, WINDOWS, DRIVE_POWER)
FIT_PROTOCOLS = ("coast-down", "brake-map", "step-load", "efficiency-map")


@dataclass
class FitResult:
    """Every estimate, the ripple orders, what is not identifiable, and the inputs."""

    estimates: dict[str, Estimate] = field(default_factory=dict)
    ripple_orders: list[dict[str, Any]] = field(default_factory=list)
    unidentifiable: dict[str, str] = field(default_factory=dict)
    sensitivity: dict[str, float] = field(default_factory=dict)
    recordings: dict[str, str] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)  # the first recording's stored config
    notes: list[str] = field(default_factory=list)
    ripple_window_s: tuple[float, float] | None = None  # the step-load's loaded window
    validation: dict[str, Any] = field(default_factory=dict)  # bench.fit.validate
    curves: dict[str, dict[str, FloatArray]] = field(default_factory=dict)  # for --plots
    runs: dict[str, Recording] = field(default_factory=dict)  # the recordings, read once

    def value(self, name: str) -> float:
        return self.estimates[name].value

    def as_dict(self) -> dict[str, Any]:
        return {
            "estimates": {k: v.as_dict() for k, v in self.estimates.items()},
            "ripple_orders": self.ripple_orders,
            "unidentifiable": self.unidentifiable,
            "sensitivity": self.sensitivity,
            "recordings": self.recordings,
            "validation": self.validation,
            "notes": self.notes,
        }


def _config(recording: Recording) -> dict[str, Any]:
    if recording.run is None or not recording.run.config_toml.strip():
        raise InputFileError(recording.path, "no stored configuration (not a bench recording)")
    try:
        return tomllib.loads(recording.run.config_toml)
    except tomllib.TOMLDecodeError as exc:
        raise InputFileError(recording.path, f"stored config is not valid TOML: {exc}") from None


def _column(recording: Recording, topic: str, name: str) -> FloatArray:
    columns = recording.topics.get(topic)
    if columns is None or name not in columns:
        raise InputFileError(recording.path, f"no {topic} {name}: cannot fit from it")
    return np.asarray(columns[name], dtype=np.float64)


def _samples(recording: Recording) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The sensor's 2 kHz samples (``t``, shaft torque, speed), else its 100 Hz readings."""
    topic = SENSOR_SAMPLES if SENSOR_SAMPLES in recording.topics else SENSOR
    return (_column(recording, topic, "t_s"), _column(recording, topic, "torque_nm"),
            _column(recording, topic, "speed_rad_s"))


def _motor_of(motor: dict[str, Any]) -> str:
    """The stored motor's name and pole pairs: recordings of one motor share them."""
    return f"{motor.get('name', '?')!r} ({motor.get('pole_pairs', '?')} pole pairs)"


def identify(paths: list[Path]) -> FitResult:
    """Every estimate the recordings allow; ``InputFileError`` for one that cannot be used."""
    result = FitResult()
    runs: dict[str, Recording] = {}
    for path in paths:
        recording = read_recording(path, warn=False, topics=FIT_TOPICS)
        name = recording.run.protocol if recording.run is not None else ""
        if name not in FIT_PROTOCOLS:
            raise InputFileError(path, f"protocol {name!r}: bench fit uses "
                                 f"{', '.join(FIT_PROTOCOLS)} recordings")
        if name in runs:
            raise InputFileError(path, f"a second {name} recording (one of each)")
        motor = _config(recording).get("motor", {})
        if result.config and _motor_of(motor) != _motor_of(result.config.get("motor", {})):
            first = Path(next(iter(result.recordings.values()))).name
            raise InputFileError(path, f"recorded with motor {_motor_of(motor)}, {first} with "
                                 f"{_motor_of(result.config.get('motor', {}))}: one motor per fit")
        runs[name] = result.runs[name] = recording
        result.recordings[name] = str(path)
        result.config = result.config or _config(recording)
    p = int(result.config.get("motor", {}).get("pole_pairs", 0))
    if p <= 0:
        raise InputFileError(paths[0], "stored config has no motor.pole_pairs")
    if "coast-down" in runs:
        _coast_down(runs["coast-down"], result)
    if "brake-map" in runs:
        _brake_map(runs["brake-map"], result, p)
    if "step-load" in runs:
        _ripple(runs["step-load"], result, p)
    if "efficiency-map" in runs:
        fit_losses(runs["efficiency-map"], result, _config(runs["efficiency-map"]))
    _electrical_rank(runs, result, p)
    return result


# -- coast-down: J, F, D, J_m ---------------------------------------------------------------------

def _coast_down(recording: Recording, result: FitResult) -> None:
    protocol = _config(recording).get("protocol", {})
    release = float(protocol.get("step_time_s", 1.5))
    settle = float(protocol.get("settle_s", 0.5))
    t, torque, speed = _samples(recording)
    before = (t >= release - settle) & (t < release)
    drag, drag_se = float(np.mean(torque[before])), float(np.std(torque[before]) /
                                                            math.sqrt(before.sum()))
    result.estimates["drag_torque_nm"] = Estimate(drag, drag_se, "Nm",
                                                  "coast-down: shaft torque before the release")
    w0 = float(np.mean(speed[before]))
    # the sensor's own noise: what its raw samples keep once the trend and every mechanical
    # order are fitted, unloaded at constant speed (under load the host's torque loop feeds the
    # sensor's noise back into the brake, and the speed really moves)
    if SENSOR_SAMPLES in recording.topics:
        step = float(np.median(np.diff(t[before])))
        orders = [k for k in range(1, 400) if k * w0 / (2 * math.pi) < 0.45 / step]
        for name, values, unit in (("sensor_torque_noise_nm", torque[before], "Nm"),
                                   ("sensor_speed_noise_rad_s", speed[before], "rad/s")):
            _, noise = fit_orders(t[before], values, w0, orders)
            result.estimates[name] = Estimate(
                noise, noise / math.sqrt(2.0 * before.sum()), unit,
                "coast-down: residual RMS of the raw samples before the release, after the "
                "trend and the mechanical orders (quantisation included)")
    coast = (t >= release + COAST_SKIP_S) & (speed > COAST_MIN_SPEED * w0)
    if coast.sum() < 20:
        raise InputFileError(recording.path, "the coast-down holds too few samples to fit")
    tc, wc = t[coast] - t[coast][0], speed[coast]

    def model(x: FloatArray, a: float, b: float, w_start: float) -> FloatArray:
        return (w_start + b / a) * np.exp(-a * x) - b / a

    guess_b = (wc[0] - wc[-1]) / max(tc[-1], 1e-6)
    popt, cov = curve_fit(model, tc, wc, p0=(1.0, guess_b, wc[0]), maxfev=20000)
    a, b = float(popt[0]), float(popt[1])
    sa, sb = float(np.sqrt(cov[0, 0])), float(np.sqrt(cov[1, 1]))
    inertia = drag / b
    inertia_se = ratio_stderr(drag, drag_se, b, sb)
    result.curves["coast_down"] = {"t_s": t[t >= release - settle], "measured":
                                   speed[t >= release - settle], "t_fit": tc + t[coast][0],
                                   "fit": model(tc, a, b, float(popt[2]))}
    result.estimates["total_inertia_kg_m2"] = Estimate(
        inertia, inertia_se, "kg m^2", "coast-down: D / (D / J) of the fitted exponential")
    viscous = a * inertia
    result.estimates["viscous_friction_nm_s"] = Estimate(
        viscous, abs(viscous) * math.hypot(sa / a, inertia_se / inertia), "Nm s/rad",
        "coast-down: (F / J) x J")
    # the rotor's share: -Ts - F w = J_m w' with w' of the fitted model; the cogging torque
    # (its order in the shaft's angle, the integral of the sampled speed) fitted beside it: it is
    # not noise, and left in the residual it widens the interval (5.9 % -> 5.1 % on the test's run)
    accel = -(a * wc + b)
    y = -torque[coast] - viscous * wc
    angle = np.concatenate([[0.0], np.cumsum(0.5 * (wc[1:] + wc[:-1]) * np.diff(tc))])
    order = int(_config(recording).get("ripple", {}).get("cogging_order", 0))
    design = np.column_stack([accel] + ([np.cos(order * angle), np.sin(order * angle)]
                                        if order > 0 else []))
    beta, se, _ = least_squares(design, y)
    result.estimates["rotor_inertia_kg_m2"] = Estimate(
        float(beta[0]), float(se[0]), "kg m^2", "coast-down: Te - Ts - F w = J_m dw/dt, Te = 0"
        + (f", the cogging order {order} fitted beside it" if order > 0 else ""))
    load = inertia - float(beta[0])
    result.estimates["load_inertia_kg_m2"] = Estimate(
        load, math.hypot(inertia_se, float(se[0])), "kg m^2", "total minus the rotor's share")


# -- brake-map: lambda, the brake's map ---------------------------------------------------------

def _brake_map(recording: Recording, result: FitResult, p: int) -> None:
    stored = _config(recording)
    protocol = stored.get("protocol", {})
    start = float(protocol.get("step_time_s", 1.0))
    peak = float(protocol.get("brake_current_max_a", 1.2))
    rate = float(protocol.get("current_ramp_a_s", 0.25))
    end = start + 3 * peak / rate  # up and down at the rate, then at twice the rate
    t = _column(recording, SENSOR, "t_s")
    torque, speed = _column(recording, SENSOR, "torque_nm"), _column(recording, SENSOR,
                                                                     "speed_rad_s")
    if SENSOR_SAMPLES in recording.topics:
        # the 100 Hz readings alias the ripple orders: take the samples' local mean instead
        # (the torque minus its ripple, sim.vibration.torque_ripple: exact on a linear ramp)
        ts, raw, _ = _samples(recording)
        slow = raw - torque_ripple(raw, float(np.median(np.diff(ts))))
        inside = (t >= ts[0]) & (t <= ts[-1])
        torque = np.where(inside, np.interp(t, ts, slow), np.nan)
    iq = np.interp(t, _column(recording, MOTOR, "t_s"), _column(recording, MOTOR, "i_q_a"))
    on = (t >= start) & (t < end) & np.isfinite(torque)
    design = np.column_stack([iq[on], np.ones(on.sum())])
    beta, se, _ = least_squares(design, torque[on])
    kt, kt_se = float(beta[0]), float(se[0])
    result.estimates["torque_constant_nm_a"] = Estimate(
        kt, kt_se, "Nm/A", "brake-map: slope of the shaft torque against i_q, constant speed")
    result.estimates["flux_linkage_wb"] = Estimate(
        kt / (1.5 * p), kt_se / (1.5 * p), "Wb", "brake-map: K_t / (1.5 p), i_d = 0")
    w = float(np.mean(speed[on]))
    result.estimates["viscous_friction_brake_map_nm_s"] = Estimate(
        -float(beta[1]) / w, float(se[1]) / w, "Nm s/rad",
        f"brake-map: -intercept / w at {w:.3g} rad/s (a check on the coast-down's)")
    before = (t >= start - 0.5) & (t < start) & np.isfinite(torque)
    drag = result.estimates.get("drag_torque_nm")
    d = drag.value if drag is not None else float(np.mean(torque[before]))
    current = np.interp(t, _column(recording, LOAD_CONTROLLER, "t_s"),
                        _column(recording, LOAD_CONTROLLER, "brake_current_a"))
    rated_a = float(stored.get("brake", {}).get("rated_current_a", 2.0))
    _brake_curve(result, t[on], current[on], torque[on] - d, rated_a)


def play_map(current: FloatArray, rated_nm: float, saturation_a: float, width_nm: float,
             rated_a: float) -> FloatArray:
    """The brake's torque along a current sequence: the static curve through a play operator
    of width ``width_nm`` (the simulated brake's model, ``sim.brake``), starting from rest."""
    static = rated_nm * np.tanh(np.abs(current) / saturation_a) / math.tanh(rated_a / saturation_a)
    out = np.empty_like(static)
    previous, half = 0.0, 0.5 * width_nm
    for k, s in enumerate(static):
        previous = min(max(previous, s - half), s + half)
        out[k] = previous
    return out


def _brake_curve(result: FitResult, t: FloatArray, current: FloatArray, torque: FloatArray,
                 rated_a: float) -> None:
    """The play operator on the static curve, with the current reading shifted by a delay ``d``
    (the torque at ``t`` from the current read at ``t + d``): at two ramp rates the delay's band
    grows with the rate and the hysteresis does not, so both are identified."""
    def model(x: FloatArray, rated: float, saturation: float, width: float,
              delay: float = 0.0) -> FloatArray:
        return play_map(np.interp(x + delay, t, current), rated, saturation, width, rated_a)

    top = float(np.max(torque))
    guess = (top * 1.5, 1.5 * rated_a, 1.0, 0.0)
    bounds = ([1e-3, 0.05 * rated_a, 0.0, -0.05], [1e5, 100.0 * rated_a, max(top, 1.0), 0.05])
    params, cov = curve_fit(model, t, torque, p0=guess, bounds=bounds, maxfev=20000)
    result.curves["brake_map"] = {"current_a": current, "measured": torque,
                                  "fit": model(t, *params)}
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    source = f"brake-map: Ts - D against the coil current, play operator, i_r = {rated_a:g} A"
    result.estimates["brake_rated_torque_nm"] = Estimate(float(params[0]), float(se[0]), "Nm",
                                                         source)
    result.estimates["brake_saturation_current_a"] = Estimate(float(params[1]), float(se[1]),
                                                              "A", source)
    result.estimates["brake_hysteresis_nm"] = Estimate(float(params[2]), float(se[2]), "Nm",
                                                       source)
    # the largest current read: uncertain by the reading's own noise (first differences of the
    # tick readings, the ramp's constant step removed, / sqrt 2), not an estimate of zero width
    steps = np.diff(current)
    reading_noise = float(np.std(steps - np.median(steps)) / math.sqrt(2.0)) if steps.size else 0.0
    result.estimates["brake_max_current_measured_a"] = Estimate(
        float(np.max(current)), reading_noise, "A",
        "brake-map: the map's range, the largest coil current read (+- the reading's noise)")
    result.estimates["brake_current_delay_s"] = Estimate(
        float(params[3]), float(se[3]), "s", "brake-map: the torque at t from the current read "
        "at t + d (two ramp rates: the hysteresis's band is the same, the delay's grows)")


# -- ripple orders ---------------------------------------------------------------------------------

def _ripple(recording: Recording, result: FitResult, p: int) -> None:
    protocol = _config(recording).get("protocol", {})
    loaded = float(protocol.get("step_time_s", 1.5)) + 1.0
    end = float(protocol.get("duration_s", 5.0))  # the safe sequence after it is no steady state
    trace = recorded_torque(recording, MEASURED)
    t_s, _, speed = _samples(recording)
    keep = (trace.t_s >= loaded) & (trace.t_s < end)
    if keep.sum() < 200:
        raise InputFileError(recording.path, "no loaded steady window for the ripple orders")
    t, te = trace.t_s[keep], trace.torque_nm[keep]
    w = float(np.mean(speed[(t_s >= loaded) & (t_s < end)]))
    nyquist = 0.5 / trace.step_s
    orders = [k for k in range(1, 400) if k * w / (2 * math.pi) < 0.9 * nyquist]
    fitted, sigma = fit_orders(t, te, w, orders)
    for k, row in fitted.items():
        amplitude, amp_se = row["amplitude_nm"], row["stderr_nm"]
        if amplitude >= RIPPLE_SIGNIFICANCE * amp_se and amplitude >= RIPPLE_MIN_NM:
            result.ripple_orders.append(order_row(k, p, w, row))
    mean = fitted[orders[0]]["mean_nm"]
    result.estimates["ripple_mean_torque_nm"] = Estimate(mean, sigma / math.sqrt(t.size), "Nm",
                                                         "step-load: loaded window, air gap")
    window = speed[(t_s >= loaded) & (t_s < end)]
    result.estimates["ripple_speed_rad_s"] = Estimate(  # the mean of the noisy samples
        w, float(np.std(window) / math.sqrt(window.size)), "rad/s",
        "step-load: loaded window, mean of the sensor's speed samples")
    result.ripple_window_s = (loaded, end)
    result.unidentifiable["sensor_bandwidth_hz"] = (
        "the orders at the sensor are the air-gap ripple times the sensor's |H(f)|, and no "
        "recording has an independent torque reference: the stored config's bandwidth is used "
        "for the correction, not identified")
    result.notes.append(f"ripple orders: {trace.correction or 'the sensor as measured'}; "
                        f"residual {sigma:.3g} Nm RMS over {t.size} samples")


# -- what the data cannot identify -----------------------------------------------------------------

def _electrical_rank(runs: dict[str, Recording], result: FitResult, p: int) -> None:
    """Sensitivity of the recorded signals to lambda, R_s, L_d, L_q at the recorded operating
    points. Recorded: i_d, i_q, speed, shaft torque (no phase voltage). The air-gap torque
    ``1.5 p (lambda i_q + (L_d - L_q) i_d i_q)`` is the only place they can enter: d/dR = 0,
    d/dL_d = -d/dL_q = 1.5 p i_d i_q (zero with i_d = 0); no voltage, so no other path."""
    i_d, i_q = [], []
    for recording in runs.values():
        if MOTOR in recording.topics:
            i_d.append(_column(recording, MOTOR, "i_d_a"))
            i_q.append(_column(recording, MOTOR, "i_q_a"))
    if not i_q:
        return
    idv, iqv = np.concatenate(i_d), np.concatenate(i_q)
    motor = result.config.get("motor", {})
    nominal = [float(motor.get(k, 1.0)) for k in ("flux_linkage_wb", "resistance_ohm",
                                                   "inductance_d_h", "inductance_q_h")]
    # d(mean Te)/d(theta) x theta at each steady operating point: i_d i_q enters as its mean
    did_iq = float(np.mean(idv * iqv)) * np.ones_like(iqv)
    jac = np.column_stack([1.5 * p * iqv, np.zeros_like(iqv), 1.5 * p * did_iq,
                           -1.5 * p * did_iq]) * np.array(nominal)
    norms = np.linalg.norm(jac, axis=0)
    scale = float(norms[0]) or 1.0
    names = ("flux_linkage_wb", "resistance_ohm", "inductance_d_h", "inductance_q_h")
    result.sensitivity.update({n: float(v / scale) for n, v in zip(names, norms, strict=True)})
    singular = np.linalg.svd(jac / scale, compute_uv=False)
    rank = int(np.sum(singular > 1e-3 * singular[0])) if singular.size else 0
    result.sensitivity["rank"] = float(rank)
    for name in names[1:]:
        relative = result.sensitivity[name]
        if name == "resistance_ohm":
            why = "no recorded signal depends on it: no phase voltage is recorded"
            if "efficiency-map" in runs:
                why = ("no phase voltage is recorded, and in the efficiency map's losses it "
                       "shares 1.5 i^2 with the bridge's R_on: only R_s + R_on "
                       "(loss_resistance_ohm)")
        elif relative < 1e-3:
            why = (f"enters the torque only through i_d i_q, mean {did_iq[0]:.2g} A^2 with i_d = 0 "
                   "control, and no phase voltage is recorded")
        else:
            why = "L_d and L_q enter only as L_d - L_q (opposite columns): not separately"
        result.unidentifiable[name] = (f"{why}; relative sensitivity {relative:.1e}, "
                                           f"rank {rank} of 4")
