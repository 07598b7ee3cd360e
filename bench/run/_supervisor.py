"""The safety supervisor: pre-flight checks, run-time limits, e-stop, and the safe sequence.

- ``preflight``: every setpoint of a schedule against ``[limits]`` before anything moves; a
  setpoint beyond a limit is a configuration error (exit 3) naming the key.
- ``Supervisor.check``: each tick, a host stall (real time: the readings checked later than
  ``max_lateness_s`` after the tick's deadline), over-speed, over-torque, over-power, brake
  and motor over-temperature, cooling-water flow, the comms watchdog (each instrument's
  freshness: no fresh sensor sample, load-controller status, brake-monitor reading or drive
  status for longer than its stale limit in seconds, the roster's roles counted here and only
  here; the drive's health frame and heartbeat by age),
  drive fault codes, load-controller alarms, the sensor's overrange bit and plausibility
  between instruments (``PLAUSIBILITY``: each pair within its band). The first violation is a
  ``Trip``.
- ``recording_trip``: a storage fault of the recording file stops the run like a limit.
- ``run_safe_sequence``: release the load (the brake current ramped down over
  ``release_ramp_s``, then free-run, brake current 0 as both the load controller and the brake
  monitor measure it), then disable the drive, each step retried
  until confirmed or its own timeout, every step logged as an event. A run whose sequence was
  not confirmed is an abort: ``unconfirmed_warning`` is the line telling the operator what may
  still be active.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Any, Protocol

from bench.config.sections import LimitsSection
from bench.errors import ConfigError, Trip
from bench.instruments import ROSTER
from bench.protocols.schedule import Schedule
from wire.drive_frames import drive_fault_name


def preflight(schedule: Schedule, limits: LimitsSection, source: str = "[protocol]") -> None:
    """Refuse a schedule whose speed, load or power setpoints exceed the limits (ConfigError)."""
    speed = schedule.speed_reference_rad_s
    if speed > limits.max_speed_rad_s:
        raise ConfigError(source, "protocol.speed_reference_rad_s",
                          f"{speed:g} rad/s exceeds limits.max_speed_rad_s = "
                          f"{limits.max_speed_rad_s:g} rad/s")
    peak = schedule.peak_load_nm()
    key = "protocol.load_levels_nm" if len(schedule.segments) > 2 else "protocol.load_torque_nm"
    if peak > limits.max_torque_nm:
        raise ConfigError(source, key, f"load {peak:g} Nm exceeds limits.max_torque_nm = "
                          f"{limits.max_torque_nm:g} Nm")
    if peak * speed > limits.max_power_w:
        raise ConfigError(source, key, f"load {peak:g} Nm at {speed:g} rad/s is "
                          f"{peak * speed:g} W, above limits.max_power_w = "
                          f"{limits.max_power_w:g} W")


@dataclass(frozen=True)
class Readings:
    """What the instruments said this tick (NaN / None where a read failed)."""

    sensor_fresh: bool
    t_s: float = 0.0  # when these were checked, on the bench clock (the deadline + late_s)
    late_s: float = 0.0  # real time: how long after the tick's deadline these were checked
    torque_nm: float = math.nan
    speed_rad_s: float = math.nan
    power_w: float = math.nan
    load_alarm: str = ""  # the load controller's active alarm bits, "" when none
    load_estop: bool = False  # the load controller's e-stop input
    sensor_overrange: bool = False  # the sensor's status bit (|torque| beyond its range)
    load_torque_nm: float = math.nan  # the load controller's measured torque
    brake_current_a: float = math.nan  # the load controller's brake current
    coil_current_a: float = math.nan  # the brake monitor's coil current
    brake_temperature_c: float = math.nan
    water_flow_l_min: float = math.nan
    drive_fresh: bool = True
    drive_speed_rad_s: float = math.nan  # the drive's own speed (a fresh DRIVE_STATUS)
    drive_health_age_s: float = 0.0  # since the last DRIVE_STATUS2
    drive_heartbeat_age_s: float = 0.0  # since the last DRIVE_HEARTBEAT
    drive_fault_code: int = 0
    motor_temperature_c: float = math.nan
    # A fresh reply of the slow instruments this tick (its heartbeat moved; False when it was
    # not read this tick: they are read in turn).
    load_controller_fresh: bool = True
    brake_monitor_fresh: bool = True
    # A role with no field of its own here (its ``fresh_field`` / ``supplies`` are not fields
    # of Readings: no check of the supervisor's names them): its freshness this tick and what
    # its newest fresh reading supplies, by role key (a role missing from ``fresh`` is stale).
    fresh: Mapping[str, bool] = field(default_factory=lambda: NONE)
    supplied: Mapping[str, Mapping[str, Any]] = field(default_factory=lambda: NONE)


NONE: Mapping[str, Any] = MappingProxyType({})
READINGS_FIELDS = frozenset(f.name for f in fields(Readings))


def recording_trip(fault: str | None) -> Trip | None:
    """A storage fault of the recording file (``Recorder.storage_fault``: a full disk, the run
    directory gone, a disk too slow) as a trip: a run that can no longer record stops like any
    other fault."""
    return None if fault is None else Trip("recording", f"recording: {fault}")


# (what, first instrument, second instrument, the Readings fields, the [limits] band, unit)
PLAUSIBILITY = (
    ("torque", "torque sensor", "load controller", "torque_nm", "load_torque_nm",
     "torque_band_nm", "Nm"),
    ("speed", "torque sensor", "motor drive", "speed_rad_s", "drive_speed_rad_s",
     "speed_band_rad_s", "rad/s"),
    ("brake current", "load controller", "brake monitor", "brake_current_a", "coil_current_a",
     "brake_current_band_a", "A"),
)


DEFAULT_PERIOD_S = 0.01  # [bench] tick_hz's default
FRESHNESS_TOLERANCE_S = 1e-9  # a stale time equal to its limit is within it


class Supervisor:
    """Run-time limits and the comms watchdog, one ``check`` per tick of ``period_s``.

    Freshness is decided in seconds: a role trips when the time since its last fresh reading
    (its stale ticks on the loop's tick grid) is longer than its limit, ``stale_limits_s``
    (role key -> s; the bench plan's, converted once from the config's ticks), by default
    each role's ``Role.stale_limit_s`` of ``limits`` at ``period_s``."""

    def __init__(self, limits: LimitsSection, *, period_s: float = DEFAULT_PERIOD_S,
                 stale_limits_s: Mapping[str, float] | None = None) -> None:
        self.limits = limits
        self.period_s = period_s
        self.stale_limit_s = {r.key: r.stale_limit_s(limits, period_s) for r in ROSTER} \
            if stale_limits_s is None else {r.key: stale_limits_s[r.key] for r in ROSTER}
        self._stale = dict.fromkeys(self.stale_limit_s, 0)  # consecutive ticks without a fresh one
        # (key, its Readings field or "" for one by key, what a fresh reading of it is)
        self._roles = tuple((r.key, r.fresh_field if r.fresh_field in READINGS_FIELDS else "",
                             r.fresh) for r in ROSTER)
        self._role_checks = tuple((r.key, r.check) for r in ROSTER if r.check is not None)
        # per pair: when the disagreement began (t_s of its first tick), None while agreeing
        self.apart_since: dict[str, float | None] = dict.fromkeys(
            (p[0] for p in PLAUSIBILITY), None)

    def check(self, r: Readings) -> Trip | None:
        """The first violated limit, or None."""
        if r.late_s > self.limits.max_lateness_s:
            return Trip("host_stall", f"host stall: this tick's readings were checked "
                        f"{r.late_s:.3f} s after its deadline (limit limits.max_lateness_s = "
                        f"{self.limits.max_lateness_s:g} s)")
        for key, fresh_field, fresh_what in self._roles:  # each instrument's freshness, counted
            fresh = getattr(r, fresh_field) if fresh_field else r.fresh.get(key, False)
            stale = 0 if fresh else self._stale[key] + 1  # here and only here
            self._stale[key] = stale
            limit_s = self.stale_limit_s[key]
            if stale * self.period_s > limit_s + FRESHNESS_TOLERANCE_S:
                return Trip("watchdog", f"comms watchdog: no {fresh_what} for {stale} ticks "
                            f"(limit {round(limit_s / self.period_s)})")
        lim = self.limits
        for what, age, age_limit in (
                ("drive health frame (DRIVE_STATUS2)", r.drive_health_age_s,
                 lim.drive_health_stale_s),
                ("drive heartbeat (DRIVE_HEARTBEAT)", r.drive_heartbeat_age_s,
                 lim.drive_heartbeat_stale_s)):
            if age > age_limit:
                return Trip("watchdog", f"comms watchdog: no {what} for {age:.3g} s "
                            f"(limit {age_limit:g} s)")
        if r.load_estop:
            return Trip("estop", "load controller reports its e-stop input")
        if r.drive_fault_code:
            return Trip("drive_fault", f"motor drive fault code {r.drive_fault_code} "
                        f"({drive_fault_name(r.drive_fault_code)})")
        if r.load_alarm:
            return Trip("load_alarm", f"load controller alarm: {r.load_alarm}")
        if r.sensor_overrange:
            return Trip("sensor_overrange", "torque sensor reports overrange (its status bit)")
        return self._check_values(r) or self._check_plausibility(r) or self._check_roles(r)

    def _check_roles(self, r: Readings) -> Trip | None:
        """The roles' own checks of what they supply by key (``Role.check``)."""
        for key, check in self._role_checks:
            values = r.supplied.get(key)
            if values is not None and (trip := check(values, self.limits)) is not None:
                return Trip(*trip)
        return None

    def _check_plausibility(self, r: Readings) -> Trip | None:
        """Two instruments measuring one quantity apart by more than its band for longer than
        ``disagreement_s`` (on the readings' own time: ticks a late real-time loop runs back to
        back are not that long) trips. A tick where either has no value (the slow instruments
        are read in turn) keeps the last comparison's verdict: a disagreement lasts until they
        agree again."""
        for what, first, second, a_field, b_field, band_key, unit in PLAUSIBILITY:
            a, b = getattr(r, a_field), getattr(r, b_field)
            band = getattr(self.limits, band_key)
            if math.isfinite(a) and math.isfinite(b):
                apart = abs(a - b) > band
                since = self.apart_since[what]
                self.apart_since[what] = (since if since is not None else r.t_s) if apart \
                    else None
            since = self.apart_since[what]
            if since is not None and r.t_s - since > self.limits.disagreement_s + 1e-9:
                return Trip("plausibility", f"plausibility: {what}: {first} {a:.4g} {unit} vs "
                            f"{second} {b:.4g} {unit} for {r.t_s - since:.3f} s (band {band:g} "
                            f"{unit}, limits.{band_key})")
        return None

    def _check_values(self, r: Readings) -> Trip | None:
        lim = self.limits
        over = [
            ("over_speed", abs(r.speed_rad_s), lim.max_speed_rad_s, "speed", "rad/s"),
            ("over_speed", abs(r.drive_speed_rad_s), lim.max_speed_rad_s, "drive speed",
             "rad/s"),
            ("over_torque", abs(r.torque_nm), lim.max_torque_nm, "torque", "Nm"),
            ("over_power", abs(r.power_w), lim.max_power_w, "power", "W"),
            ("brake_over_temperature", r.brake_temperature_c, lim.max_brake_temperature_c,
             "brake coil temperature", "°C"),
            ("motor_over_temperature", r.motor_temperature_c, lim.max_motor_temperature_c,
             "motor temperature", "°C"),
        ]
        for cause, value, limit, what, unit in over:
            if math.isfinite(value) and value > limit:
                return Trip(cause, f"{what} {value:.5g} {unit} above the limit {limit:g} {unit}")
        flow = r.water_flow_l_min
        if math.isfinite(flow) and flow < lim.min_water_flow_l_min:
            return Trip("water_flow", f"cooling-water flow {flow:.3g} l/min below the limit "
                        f"{lim.min_water_flow_l_min:g} l/min")
        return None


class SafeTarget(Protocol):
    """What the safe sequence commands: the bench seen by the runner."""

    def release_load(self) -> None:
        """Bring the brake current down (a ramp, then free-run with a zero setpoint); called
        every tick until the release is confirmed."""

    def load_free_running(self) -> bool:
        """True once the free-run command has been sent (the ramp, if any, is over)."""

    def brake_current_a(self) -> float:
        """The brake's excitation current as the load controller measures it now."""

    def coil_current_a(self) -> float:
        """The brake coil's current as the brake monitor measures it now (the second,
        independent confirmation of the release)."""

    def disable_drive(self) -> None:
        """Command the motor drive off."""

    def drive_disabled(self) -> bool:
        """True once the drive reports itself disabled."""

    def wait_tick(self) -> None:
        """Let one tick of bench time pass (the simulated world advances with it)."""

    def bench_time_s(self) -> float:
        """The bench clock now."""


@dataclass
class SafeStepResult:
    """The outcome of one step of the safe sequence."""

    name: str
    confirmed: bool
    elapsed_s: float
    attempts: int
    error: str = ""


@dataclass
class SafeSequenceResult:
    steps: list[SafeStepResult] = field(default_factory=list)

    @property
    def completed(self) -> bool:
        return all(step.confirmed for step in self.steps)

    @property
    def unconfirmed(self) -> list[str]:
        return [step.name for step in self.steps if not step.confirmed]


# step -> what may still be active and what to check, for the operator
UNCONFIRMED = {
    "release load": "the load may still be applied: check the load controller (mode free-run, "
                    "brake current 0 A) and the brake before going near the bench",
    "disable drive": "the motor drive may still be enabled: check its state on CAN and its "
                     "enable input, and use the bench's hardware stop",
}


def unconfirmed_warning(result: SafeSequenceResult) -> str | None:
    """One line for the console when a step of the safe sequence was not confirmed."""
    if result.completed:
        return None
    return "WARNING: safe sequence not confirmed: " + "; ".join(
        f"{name}: {UNCONFIRMED.get(name, 'check the bench')}" for name in result.unconfirmed)


Log = Callable[[str, str], None]  # (level, message)


# The virtual clock: bench time stands still while a transaction fails (its retries cost wall
# time only), so a step gets its timeout in bench time, with this many times it in wall time as
# the net (a 0.1 s fault at the release once ended it after 4 attempts and 0.03 s of bench time).
VIRTUAL_WALL_FACTOR = 3.0


def run_safe_sequence(target: SafeTarget, limits: LimitsSection, log: Log, *,
                      wall_factor: float = 1.0) -> SafeSequenceResult:
    """Release the load, then disable the drive; each step retried every tick until confirmed or
    its timeout: bench time, or ``wall_factor`` times it in wall time, whichever runs out first
    (1 in real time, ``VIRTUAL_WALL_FACTOR`` on the virtual clock). Never raises."""
    released = limits.released_current_a

    def load_released() -> bool:
        if not target.load_free_running():
            return False
        currents = (target.brake_current_a(), target.coil_current_a())
        return all(math.isfinite(current) and abs(current) <= released for current in currents)

    steps = (
        ("release load", target.release_load, load_released, limits.release_timeout_s),
        ("disable drive", target.disable_drive, target.drive_disabled, limits.disable_timeout_s),
    )
    result = SafeSequenceResult()
    for name, command, confirmed, timeout_s in steps:
        log("info", f"safe sequence: {name}")
        step = _run_step(target, name, command, confirmed, timeout_s, wall_factor * timeout_s)
        result.steps.append(step)
        if step.confirmed:
            log("info", f"safe sequence: {name}: done in {step.elapsed_s:.3f} s")
        else:
            why = f" ({step.error})" if step.error else ""
            log("error", f"safe sequence: {name}: not confirmed within {timeout_s:g} s{why}")
    return result


def _run_step(
    target: SafeTarget,
    name: str,
    command: Callable[[], None],
    confirmed: Callable[[], bool],
    timeout_s: float,
    wall_timeout_s: float,
) -> SafeStepResult:
    bench_start = _safe_time(target)
    wall_start = time.monotonic()
    attempts = 0
    error = ""
    while True:
        attempts += 1
        try:
            command()
            if confirmed():
                return SafeStepResult(name, True, _elapsed(target, bench_start, wall_start),
                                      attempts)
        except Exception as exc:  # the sequence must go on whatever the bus does
            error = f"{type(exc).__name__}: {exc}"
        bench = _safe_time(target) - bench_start
        wall = time.monotonic() - wall_start
        if not bench < timeout_s or wall >= wall_timeout_s:  # NaN bench time: out of time
            return SafeStepResult(name, False, _elapsed(target, bench_start, wall_start),
                                  attempts, error)
        try:
            target.wait_tick()
        except Exception as exc:
            error = f"{type(exc).__name__}: {exc}"
            time.sleep(0.001)


def _safe_time(target: SafeTarget) -> float:
    try:
        return target.bench_time_s()
    except Exception:
        return math.nan


def _elapsed(target: SafeTarget, bench_start: float, wall_start: float) -> float:
    """The step's time as reported: bench time (wall time when there is none)."""
    bench = _safe_time(target) - bench_start
    return bench if math.isfinite(bench) else time.monotonic() - wall_start
