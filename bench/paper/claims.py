"""Every number the paper states, with how ours is measured and why they may differ.

The paper's values here are the reference column of the report, typed in from the text (section
given). Our values are never typed in: each claim names a key of the measurements that
:mod:`bench.paper.reproduce` computes from the runs, and the verdict is decided from it:

- ``agrees``: ours is within the claim's tolerance of the paper's;
- ``agrees (calibrated)``: it is, because a configuration value was chosen to match;
- ``agrees (by construction)``: it is, because ours is computed from the same inputs the paper's
  number is (the config's wheel radius, the commanded load...): a consistency check, not a result;
- ``differs``: it is not;
- ``not measurable``: the run gives no value, or the effect the claim is about is below
  :data:`MEASURABLE_GROWTH_PCT`.

Every verdict other than a plain ``agrees`` comes with a one-line reason (templates filled with
measured numbers); the longer note says why they differ or how agreement was built in.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

Measured = Mapping[str, float]
Check = Callable[[float, Measured], bool]
Measurable = Callable[[Measured], str | None]  # the reason it is not measurable, or None

VERDICTS = ("agrees", "agrees (calibrated)", "agrees (by construction)", "differs",
            "not measurable")
# An RMS change smaller than this is no measurable effect: under the paper's own smallest
# quoted growth (4.3 %) by an order of magnitude, and within what a change of road sample moves.
MEASURABLE_GROWTH_PCT = 0.5


def about(value: float, *, rel: float = 0.0, abs_: float = 0.0) -> Check:
    """Within ``rel`` (fraction) or ``abs_`` of ``value``, whichever is wider."""
    band = max(rel * abs(value), abs_)
    return lambda ours, _m: abs(ours - value) <= band


def between(low: float, high: float) -> Check:
    return lambda ours, _m: low <= ours <= high


def below_key(key: str, *, at_least_fraction: float = 0.0) -> Check:
    """Below the measured ``key``, and at least ``at_least_fraction`` of it ("slightly lower")."""
    return lambda ours, m: at_least_fraction * m[key] <= ours < m[key]


def positive() -> Check:
    return lambda ours, _m: ours > 0


def any_growth_at_least(*keys: tuple[str, str], pct: float = MEASURABLE_GROWTH_PCT) -> Measurable:
    """Measurable when at least one of the RMS growths ``keys`` ((label, key) pairs) is ``pct``
    % or more."""

    def reason(m: Measured) -> str | None:
        values = [float(m.get(key, math.nan)) for _, key in keys]
        if any(math.isfinite(v) and abs(v) >= pct for v in values):
            return None
        shown = ", ".join(f"{label} {v:+.2f} %" for (label, _), v in zip(keys, values,
                                                                          strict=True))
        return f"the ripple changes the RMS by less than {pct:g} % ({shown})"

    return reason


@dataclass(frozen=True)
class Claim:
    """One statement of the paper and the measurement it is compared with."""

    number: int
    section: str
    statement: str
    paper: str  # the paper's value as text, with its unit
    ours: str  # key of the measurement (full torque, eq. 5, for the vibration claims)
    unit: str
    definition: str  # how ours is measured (a template)
    agrees: Check
    note: str  # why they differ, or how agreement was built in (a template)
    short: str  # the same in one line: the reason printed beside a verdict (a template)
    calibrated: str = ""  # the config value chosen to match, if any
    calibration: str = ""  # how it was chosen: the reason beside "agrees (calibrated)"
    construction: str = ""  # why ours equals the paper's by construction (a template), if so
    ripple_only: str | None = None  # key of the same measurement from the ripple alone
    seed_range: str | None = None  # key prefix of the min/max over road seeds
    measurable: Measurable | None = None  # whether the effect is there to be judged

    def value(self, measured: Measured) -> float:
        return float(measured.get(self.ours, math.nan))

    def status(self, measured: Measured) -> str:
        return self.verdict(measured)[0]

    def verdict(self, measured: Measured) -> tuple[str, str | None]:
        """The verdict (one of :data:`VERDICTS`) and its reason (None for a plain agreement)."""
        value = self.value(measured)
        if not math.isfinite(value):
            return "not measurable", f"the runs gave no value for {self.ours}"
        missing = self.measurable(measured) if self.measurable is not None else None
        if missing is not None:
            return "not measurable", missing
        if not self.agrees(value, measured):
            return "differs", fill(self.short, measured)
        if self.construction:
            return "agrees (by construction)", fill(self.construction, measured)
        if self.calibrated:
            return "agrees (calibrated)", fill(self.calibration or self.short, measured)
        return "agrees", None


def fill(template: str, measured: Measured) -> str:
    """A template with ``{key:fmt}`` fields from the measurements (missing ones as ``?``)."""
    return template.format_map(_Lenient(measured))


class _Lenient(dict[str, float]):
    def __init__(self, measured: Measured) -> None:
        super().__init__(measured)

    def __missing__(self, key: str) -> float:
        return math.nan


_VIB = ("Window peak of |y| in [c - {window_half_s:g} s, c + {window_half_s:g} s], with minus "
        "without, in % of without; class {road_class} road at {road_speed_m_s:g} m/s, seed "
        "{road_seed:.0f}; Fe from the bench's ground-truth torque.")
_FULL_VS_RIPPLE = (
    "With the full torque (eq. 5) Fe carries the load level: after the step it is a static "
    "{ctx_late_fe_mean_n:.0f} N that sinks the wheel by {ctx_tyre_offset_mm:.1f} mm and offsets "
    "Ft by the same force, so a window peak moves by that offset's share of the road-only peak, "
    "up or down with the road's sign in the window (seeds 0-{seeds_last:.0f} give "
    "{{range}}). The ripple alone ({ctx_late_fe_ripple_pp_n:.0f} N peak-to-peak at 64-764 Hz) "
    "moves it by {{ripple}}. The paper does not say how its growth rates were measured (window, "
    "peak or RMS, full or fluctuating torque)."
)

CLAIMS: tuple[Claim, ...] = (
    Claim(1, "§4.1 eq. (7)", "motor speed at 30 m/s on a 600 mm tyre", "955 rpm",
          "eq7_speed_rpm", "rpm",
          "u / (2 pi r) x 60 with the replay speed and the vehicle's wheel radius "
          "({vehicle_r_m:g} m)",
          about(955.0, rel=0.01),
          "The wheel radius or the speed differs from the paper's 0.3 m and 30 m/s.",
          short="the replay's speed or the vehicle's wheel radius is not the paper's 30 m/s, 0.3 m",
          construction="eq. (7) evaluated on the paper's own inputs ({road_speed_m_s:g} m/s, "
          "r = {vehicle_r_m:g} m from the config)"),
    Claim(2, "§4.1 eq. (8)", "rated torque of the 10 kW motor at that speed", "100 Nm",
          "eq8_torque_nm", "Nm",
          "9550 P / n with motor.rated_power_w = {motor_rated_power_w:.0f} W and n of row 1",
          about(100.0, rel=0.01),
          "The motor's rated power or the speed of row 1 differs from the paper's.",
          short="the motor's rated power or row 1's speed is not the paper's",
          construction="eq. (8) evaluated on the paper's own inputs (rated power "
          "{motor_rated_power_w:.0f} W from the config, row 1's speed)"),
    Claim(3, "§4.2, Fig. 4", "simulation: no-load torque fluctuates around 0", "about 0 Nm",
          "model_no_load_torque_nm", "Nm",
          "pure model: mean Te over [step - 0.5 s, step)",
          about(0.0, abs_=0.5),
          "The model configuration has friction or drag that the paper's F = 0 excludes.",
          short="the model has friction or drag ({model_drag_torque_nm:g} Nm) that F = 0 excludes",
          construction="the paper preset has F = 0 and no drag: unloaded, Te is 0 by "
          "construction"),
    Claim(4, "§4.2, Fig. 5", "simulation: reaches the target speed 100 rad/s", "in 0.5 s",
          "model_time_to_target_s", "s",
          "pure model: first sample at 99 % of the speed reference (90 %: "
          "{model_rise_90_s:.3f} s)",
          about(0.5, abs_=0.05),
          "Our speed reference is ramped at control.speed_ramp_rad_s2 = "
          "{model_speed_ramp_rad_s2:g} rad/s^2, chosen to give the paper's 0.5 s: with Table 1's "
          "J = 0.0008 kg m^2 an unramped step reaches 100 rad/s in milliseconds; the paper does "
          "not state its reference.",
          calibrated="control.speed_ramp_rad_s2",
          short="the speed-reference ramp ({model_speed_ramp_rad_s2:g} rad/s^2) does not give "
          "0.5 s",
          calibration="control.speed_ramp_rad_s2 = {model_speed_ramp_rad_s2:g} rad/s^2 was "
          "chosen to give 0.5 s"),
    Claim(5, "§4.2, Fig. 4", "simulation: torque stabilises at the 100 Nm load", "100 Nm",
          "model_loaded_torque_nm", "Nm",
          "pure model: mean Te over [step + 1 s, end]",
          about(100.0, rel=0.02),
          "The load or the friction of the model differs from the paper's.",
          short="the model's load or friction differs from the paper's",
          construction="the model applies the commanded {model_load_torque_nm:g} Nm at the "
          "shaft and has no friction: in steady state Te equals it"),
    Claim(6, "§4.2 and §5", "simulation: torque fluctuates around 100 Nm (harmonic torque), "
          "slightly less than the experiment", "slightly below the bench's",
          "model_torque_ripple_pct", "% p-p",
          "pure model: peak-to-peak / mean Te over [step + 1 s, end]; bench: "
          "{bench_torque_ripple_pct:.1f} %",
          below_key("bench_torque_ripple_pct", at_least_fraction=0.5),
          "The paper preset is the ideal dq model of eq. (9)-(12), which has no torque ripple by "
          "construction; the fluctuation in the paper's simulation must come from parts of its "
          "Simulink model that are not described. Our ripple comes from modelled causes "
          "(cogging, flux harmonics, current-sensor errors: configs/motor/paper-bench.toml), "
          "which give {truth_torque_ripple_pct:.1f} % in the bench's ground truth.",
          short="Table 1's ideal dq model has no ripple; the paper's simulated ripple comes from "
          "parts of its model it does not describe"),
    Claim(7, "§5, Fig. 5", "bench: reaches the target speed 100 rad/s", "in 0.6 s",
          "bench_time_to_target_s", "s",
          "bench sensor: first sample at 99 % of the reference (90 %: {bench_rise_90_s:.2f} s)",
          about(0.6, abs_=0.05),
          "The simulated bench's drive follows the same speed-reference ramp as the model, and "
          "the extra load inertia ({bench_load_inertia_kg_m2:g} kg m^2) costs only "
          "{bench_ramp_torque_nm:.2f} Nm during the ramp; the paper's motor was started with a "
          "pedal (§5), at a rate it does not state.",
          short="the bench drive follows the same speed ramp; the paper's pedal start is not "
          "described"),
    Claim(8, "§5, Fig. 5", "bench: after the load step the speed is steady again", "in 0.6 s",
          "bench_recovery_smoothed_s", "s",
          "bench sensor: from the step until the 0.1 s moving mean stays within 1 % of the "
          "reference (raw samples: {bench_recovery_strict_s:.2f} s)",
          about(0.6, rel=0.3),
          "Our drive's speed loop ({bench_speed_bandwidth_hz:g} Hz bandwidth, stiff coupling) "
          "recovers the {bench_speed_dip_rad_s:.1f} rad/s dip in about "
          "{bench_recovery_smoothed_s:.2f} s; the paper's drive and its tuning are not described. "
          "On raw samples the 1 % band is only held for good from {bench_recovery_strict_s:.2f} s "
          "because the loaded speed ripple ({bench_speed_ripple_pct:.1f} % p-p) is wider than "
          "the band.",
          short="our {bench_speed_bandwidth_hz:g} Hz speed loop; the paper's drive tuning is not "
          "described"),
    Claim(9, "§5 and §5 summary", "bench: speed fluctuation after the load",
          "about 2 % (3 % in the summary)",
          "bench_speed_ripple_pct", "% p-p",
          "bench sensor: peak-to-peak / mean speed over [step + 1 s, end]",
          between(1.5, 3.5),
          "The speed ripple follows from the torque ripple sources and the speed loop; their "
          "amplitudes in configs/motor/paper-bench.toml were chosen to give the paper's 2-3 %.",
          calibrated="ripple.* amplitudes",
          short="the ripple amplitudes chosen for 2-3 % give {bench_speed_ripple_pct:.2f} % here",
          calibration="the ripple amplitudes of configs/motor/paper-bench.toml and the "
          "{bench_speed_bandwidth_hz:g} Hz speed loop were chosen so that the speed shows "
          "2-3 %"),
    Claim(10, "§5, Fig. 4", "bench: unloaded torque (axle friction, brake drag)", "about 2 Nm",
          "bench_no_load_torque_nm", "Nm",
          "bench sensor: mean torque over [step - 0.5 s, step)",
          about(2.0, rel=0.25),
          "The no-load torque is the configured drag mechanics.drag_torque_nm = "
          "{bench_drag_torque_nm:g} Nm, the paper's own measurement.",
          calibrated="mechanics.drag_torque_nm",
          short="the configured drag ({bench_drag_torque_nm:g} Nm) is not the paper's 2 Nm",
          calibration="mechanics.drag_torque_nm = {bench_drag_torque_nm:g} Nm is the paper's "
          "own measurement"),
    Claim(11, "§5, Fig. 4", "bench: load torque steady after the step", "after 0.5 s",
          "bench_settling_smoothed_s", "s",
          "bench sensor: from the step until the 0.1 s moving mean stays within 5 % of the load "
          "(raw samples: {bench_settling_strict_s:.2f} s)",
          about(0.5, rel=0.3),
          "Our host torque loop (PI with the brake's feed-forward, bench.torque_loop) brings the "
          "sensor torque to the load in about {bench_settling_smoothed_s:.2f} s; the paper's "
          "load controller and its tuning are not described. On raw samples the ±5 % band "
          "is about as wide as the ripple, so it is only held for good from "
          "{bench_settling_strict_s:.2f} s.",
          short="our host torque loop settles in {bench_settling_smoothed_s:.2f} s; the paper's "
          "load controller is not described"),
    Claim(12, "§5 and §5 summary", "bench: torque fluctuation after the load", "about 10 %",
          "bench_torque_ripple_pct", "% p-p",
          "bench sensor: peak-to-peak / mean torque over [step + 1 s, end], from the sensor's "
          "own samples (/bench/sensor_samples) when the run read them",
          about(10.0, rel=0.3),
          "The ripple amplitudes in configs/motor/paper-bench.toml were chosen to give the "
          "paper's 10 %; the sensor measures the shaft torque (part of the air-gap ripple "
          "accelerates the rotor), and its bandwidth and noise shape what is measured "
          "(ground truth, air-gap torque: {truth_torque_ripple_pct:.1f} %).",
          calibrated="ripple.* amplitudes",
          short="the ripple amplitudes chosen for 10 % give {bench_torque_ripple_pct:.1f} % here",
          calibration="the ripple amplitudes of configs/motor/paper-bench.toml were chosen to "
          "give 10 %"),
    Claim(13, "§6.3, Fig. 10", "tyre load Ft: peak growth near 0.1 s", "about 54 %",
          "vib_ft_peak_early", "%", _VIB, about(54.0, rel=0.3),
          "At {ctx_early_centre_s:g} s the motor is still on its speed ramp: Te is "
          "{ctx_early_torque_mean_nm:.1f} Nm, so Fe = Te / r is {ctx_early_fe_mean_n:.0f} N "
          "(ripple {ctx_early_fe_ripple_pp_n:.0f} N p-p) beside a road-only Ft peak of "
          "{ctx_early_ft_peak_without_n:.0f} N in that window (seeds 0-{seeds_last:.0f}: "
          "{{range}}). 54 % would need several hundred N of motor force at 0.1 s; the paper "
          "gives neither its torque there nor how the growth was measured.",
          ripple_only="rip_ft_peak_early", seed_range="ft_peak_early",
          short="at 0.1 s the motor is still on its ramp ({ctx_early_fe_mean_n:.0f} N of Fe "
          "beside a {ctx_early_ft_peak_without_n:.0f} N road-only peak)"),
    Claim(14, "§6.3, Fig. 10", "tyre load Ft: growth near 1.7 s (ripple stable)", "about 7.6 %",
          "vib_ft_peak_late", "%", _VIB, about(7.6, rel=0.3), _FULL_VS_RIPPLE,
          ripple_only="rip_ft_peak_late", seed_range="ft_peak_late",
          short="with the full torque (eq. 5) the 100 Nm step is a static "
          "{ctx_late_fe_mean_n:.0f} N push"),
    Claim(15, "§6.3, Fig. 9", "sprung-mass input Fn: growth near 1.7 s", "about 4.3 %",
          "vib_fn_peak_late", "%", _VIB, about(4.3, rel=0.3),
          "A constant Fe lowers wheel and body together (no suspension deflection), so Fn "
          "changes only through the transient the load step at the step time starts in the body "
          "mode; that change has the sign of the road in the window (seeds 0-{seeds_last:.0f}: "
          "{{range}}). The ripple alone moves it by {{ripple}}.",
          ripple_only="rip_fn_peak_late", seed_range="fn_peak_late",
          short="a static Fe does not reach the body; the load step's transient has the road's "
          "sign"),
    Claim(16, "§6.3, Fig. 11", "wheel acceleration: growth near 0.1 s", "about 49 %",
          "vib_z1dd_peak_early", "%", _VIB, about(49.0, rel=0.3),
          "Fe accelerates the wheel by Fe / (m1 + m3): the {ctx_early_fe_ripple_pp_n:.0f} N "
          "p-p of ripple at 0.1 s is {ctx_early_z1dd_from_ripple:.2f} m/s^2 p-p against "
          "road-induced peaks of {ctx_early_z1dd_peak_without:.0f} m/s^2 (seeds "
          "0-{seeds_last:.0f}: {{range}}). The paper's 49 % is not reachable with eq. (1)-(5), "
          "Table 2 and a motor torque of this size.",
          ripple_only="rip_z1dd_peak_early", seed_range="z1dd_peak_early",
          short="the car filters the ripple orders hard: {ctx_early_z1dd_from_ripple:.2f} m/s^2 "
          "p-p against {ctx_early_z1dd_peak_without:.0f} m/s^2 road peaks"),
    Claim(17, "§6.3, Fig. 11", "wheel acceleration: growth near 1.7 s", "about 14.7 %",
          "vib_z1dd_peak_late", "%", _VIB, about(14.7, rel=0.3),
          "The static part of Fe adds no acceleration; the ripple ({ctx_late_fe_ripple_pp_n:.0f} "
          "N p-p) gives {ctx_late_z1dd_from_ripple:.2f} m/s^2 p-p against road-induced peaks of "
          "{ctx_late_z1dd_peak_without:.0f} m/s^2 (seeds 0-{seeds_last:.0f}: {{range}}; ripple "
          "alone: {{ripple}}).",
          ripple_only="rip_z1dd_peak_late", seed_range="z1dd_peak_late",
          short="the car filters the ripple orders hard: {ctx_late_z1dd_from_ripple:.2f} m/s^2 "
          "p-p against {ctx_late_z1dd_peak_without:.0f} m/s^2 road peaks"),
    Claim(18, "§6.3, Fig. 12", "body acceleration: peak near 1.7 s grows", "about 7 %",
          "vib_z2dd_peak_late", "%", _VIB, about(7.0, rel=0.3),
          "The body feels Fe only through the suspension: the load step excites the body mode, "
          "whose transient adds to or subtracts from the road's peak in the window (seeds "
          "0-{seeds_last:.0f}: {{range}}); the ripple alone moves it by {{ripple}}. By eq. (2) "
          "and (4), m2 z2'' = Fn at every instant, so this row and row 15 are one measurement "
          "(ours: {vib_z2dd_peak_late:+.2f} % and {vib_fn_peak_late:+.2f} %); the paper's 7 % "
          "and 4.3 % cannot both hold for the same window.",
          ripple_only="rip_z2dd_peak_late", seed_range="z2dd_peak_late",
          short="the same number as row 15 (m2 z2'' = Fn); the body feels only the load step's "
          "transient"),
    Claim(19, "§6.3 conclusion", "the ripple affects the wheel (tyre grip Ft) more than the body "
          "(Fn)", "Ft growth > Fn growth",
          "rip_ft_minus_fn_rms_growth", "points",
          "RMS growth of Ft minus RMS growth of Fn over the run, with Fe from the ripple alone "
          "(Ft {rip_ft_rms:+.2f} %, Fn {rip_fn_rms:+.2f} %; with the full torque, whose static "
          "load push is no ripple: Ft {vib_ft_rms:+.2f} %, Fn {vib_fn_rms:+.2f} %)",
          positive(),
          "The paper concludes from its growth rates that the torque ripple affects the tyre "
          "load more than the body. Judged on the ripple alone (the torque minus its 50 ms "
          "moving mean), the RMS of Ft changes by {rip_ft_rms:+.2f} % and that of Fn by "
          "{rip_fn_rms:+.2f} %. With the full torque Ft grows {vib_ft_rms:+.2f} %, but that is "
          "the static {ctx_late_fe_mean_n:.0f} N of the 100 Nm load, not the ripple.",
          short="with the ripple alone Ft changes {rip_ft_rms:+.2f} %, Fn {rip_fn_rms:+.2f} %: "
          "the tyre load grows less than the body input",
          measurable=any_growth_at_least(("Ft", "rip_ft_rms"), ("Fn", "rip_fn_rms"))),
)
