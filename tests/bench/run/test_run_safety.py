"""Safety as units, against fake roles (no pty, no bus): every trip of the supervisor with its
cause, each freshness limit, which trip wins, and the order of the safe sequence (release the
load, confirmed twice, before the drive is disabled) on a fake target and on
``BenchSafeTarget`` over a fake bench."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace

import pytest

from bench.backends.base import PollPlan
from bench.config.sections import LimitsSection
from bench.run import (
    BenchSafeTarget,
    InstrumentPoller,
    LoopState,
    Readings,
    RunRecord,
    StopFlag,
    Supervisor,
    TorquePi,
    recording_trip,
    run_safe_sequence,
)
from tests.bench.run.fake_roles import FakeBackend
from wire.registers import LoadMode

LIMITS = LimitsSection()
OK = dict(sensor_fresh=True, torque_nm=100.0, speed_rad_s=100.0, power_w=10_000.0,
          brake_current_a=1.0, coil_current_a=1.0, load_torque_nm=100.0,
          drive_speed_rad_s=100.0, brake_temperature_c=40.0, water_flow_l_min=4.0,
          motor_temperature_c=60.0)


def _check(**change: object) -> str | None:
    trip = Supervisor(LIMITS).check(Readings(**{**OK, **change}))  # type: ignore[arg-type]
    return None if trip is None else trip.cause


# -- every trip ----------------------------------------------------------------------------------

@pytest.mark.parametrize(("change", "cause"), [
    ({"late_s": 0.11}, "host_stall"),
    ({"speed_rad_s": -131.0, "power_w": 0.0}, "over_speed"),
    ({"drive_speed_rad_s": 131.0}, "over_speed"),
    ({"torque_nm": 151.0, "load_torque_nm": 151.0, "power_w": 0.0}, "over_torque"),
    ({"power_w": -15_001.0}, "over_power"),
    ({"brake_temperature_c": 110.5}, "brake_over_temperature"),
    ({"motor_temperature_c": 140.5}, "motor_over_temperature"),
    ({"water_flow_l_min": 0.9}, "water_flow"),
    ({"drive_fault_code": 2}, "drive_fault"),
    ({"drive_fault_code": -1}, "drive_fault"),
    ({"load_alarm": "speed"}, "load_alarm"),
    ({"load_estop": True}, "estop"),
    ({"sensor_overrange": True}, "sensor_overrange"),
    ({"drive_health_age_s": 0.31}, "watchdog"),
    ({"drive_heartbeat_age_s": 0.31}, "watchdog"),
])
def test_every_limit_trips_with_its_cause_and_not_below_it(change: dict[str, object],
                                                           cause: str) -> None:
    assert _check() is None
    assert _check(**change) == cause
    below = {k: (v * 0.95 if isinstance(v, float) and abs(v) > 1 else
                 0.29 if k.endswith("age_s") else 0.09 if k == "late_s" else None)
             for k, v in change.items()}
    if all(v is not None for v in below.values()) and cause not in ("water_flow",):
        assert _check(**below) is None, below


def test_unknown_values_never_trip_a_limit() -> None:
    assert Supervisor(LIMITS).check(Readings(sensor_fresh=True)) is None


@pytest.mark.parametrize(("field_name", "device", "limit"), [
    ("sensor_fresh", "sensor", LIMITS.stale_limit("sensor")),
    ("drive_fresh", "drive", LIMITS.stale_limit("drive")),
    ("load_controller_fresh", "load_controller", LIMITS.stale_limit("load_controller")),
    ("brake_monitor_fresh", "brake_monitor", LIMITS.stale_limit("brake_monitor")),
])
def test_each_freshness_limit_trips_one_tick_after_it(field_name: str, device: str,
                                                      limit: int) -> None:
    sup = Supervisor(LIMITS)
    stale = Readings(**{**OK, field_name: False})  # type: ignore[arg-type]
    assert all(sup.check(stale) is None for _ in range(limit))
    assert sup.check(Readings(**OK)) is None  # a fresh one starts the count again
    assert all(sup.check(stale) is None for _ in range(limit))
    trip = sup.check(stale)
    assert trip is not None and trip.cause == "watchdog"
    assert f"for {limit + 1} ticks (limit {limit})" in trip.message


def test_freshness_is_decided_in_seconds_on_the_tick_grid() -> None:
    """A limit in seconds that is no whole number of ticks: at 20 ms a tick, 0.05 s of stale
    readings is within it after two ticks (0.04 s) and over it at the third (0.06 s); the limit
    of each role is its own."""
    limits_s = {"sensor": 0.05, "drive": 1.0, "load_controller": 1.0, "brake_monitor": 1.0}
    sup = Supervisor(LIMITS, period_s=0.02, stale_limits_s=limits_s)
    stale = Readings(**{**OK, "sensor_fresh": False})  # type: ignore[arg-type]
    assert sup.check(stale) is None and sup.check(stale) is None
    trip = sup.check(stale)
    assert trip is not None and trip.cause == "watchdog" and "fresh sensor sample" in trip.message
    assert sup.stale_limit_s == limits_s


def test_the_config_ticks_become_seconds_at_the_run_tick() -> None:
    """``limits.<key>_stale_ticks`` are ticks of the run's own tick: the same count is twice
    as long at half the rate (the supervisor's default limits, and the bench plan's)."""
    limits = LimitsSection(load_controller_stale_ticks=20)
    assert Supervisor(limits, period_s=0.01).stale_limit_s["load_controller"] == \
        pytest.approx(0.2)
    assert Supervisor(limits, period_s=0.02).stale_limit_s["load_controller"] == \
        pytest.approx(0.4)


@pytest.mark.parametrize(("a", "b", "what"), [
    ({"torque_nm": 100.0}, {"load_torque_nm": 111.0}, "torque"),
    ({"speed_rad_s": 100.0}, {"drive_speed_rad_s": 111.0}, "speed"),
    ({"brake_current_a": 1.0}, {"coil_current_a": 1.6}, "brake current"),
])
def test_each_plausibility_pair_trips_only_after_lasting_disagreement(
        a: dict[str, float], b: dict[str, float], what: str) -> None:
    sup = Supervisor(LIMITS)
    apart = {**OK, **a, **b}
    lasting = LIMITS.disagreement_s
    assert sup.check(Readings(**{**apart, "t_s": 0.0})) is None  # type: ignore[arg-type]
    assert sup.check(Readings(**{**apart, "t_s": lasting})) is None  # type: ignore[arg-type]
    trip = sup.check(Readings(**{**apart, "t_s": lasting + 0.01}))  # type: ignore[arg-type]
    assert trip is not None and trip.cause == "plausibility" and what in trip.message
    again = Supervisor(LIMITS)  # agreeing in between starts it again
    assert again.check(Readings(**{**apart, "t_s": 0.0})) is None  # type: ignore[arg-type]
    assert again.check(Readings(**{**OK, "t_s": lasting})) is None  # type: ignore[arg-type]
    assert again.check(Readings(**{**apart, "t_s": lasting + 0.01})) is None  # type: ignore[arg-type]


def test_a_storage_fault_trips_and_none_does_not() -> None:
    assert recording_trip(None) is None
    trip = recording_trip("disk full")
    assert trip is not None and trip.cause == "recording" and trip.message == "recording: disk full"


def test_the_first_violation_wins_in_a_fixed_order() -> None:
    """A stall before everything (the readings are old), the watchdog before the values."""
    everything = {**OK, "late_s": 1.0, "sensor_fresh": False, "speed_rad_s": 200.0,
                  "load_estop": True}
    sup = Supervisor(LimitsSection(watchdog_ticks=1))
    assert sup.check(Readings(**everything)).cause == "host_stall"  # type: ignore[arg-type,union-attr]
    del everything["late_s"]
    assert sup.check(Readings(**{**OK, "sensor_fresh": False})) is None  # type: ignore[arg-type]
    assert sup.check(Readings(**everything)).cause == "watchdog"  # type: ignore[arg-type,union-attr]
    everything["sensor_fresh"] = True
    assert sup.check(Readings(**everything)).cause == "estop"  # type: ignore[arg-type,union-attr]


def test_a_stop_flag_is_a_stop_request_from_any_thread() -> None:
    import threading

    stop, seen = StopFlag(), []
    stop.on_signal = lambda name, n: seen.append((name, n))
    assert stop.requested is None
    threads = [threading.Thread(target=stop.request, args=(f"r{i}",)) for i in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert stop.requested in ("r0", "r1")
    stop.poll()
    assert [n for _, n in seen] == [1, 2]
    stop.poll()
    assert len(seen) == 2  # each reported once


# -- the order of the safe sequence --------------------------------------------------------------

@dataclass
class Target:
    """A fake SafeTarget: the currents fall by ``step_a`` a tick once released."""

    log: list[str] = field(default_factory=list)
    t: float = 0.0
    brake_a: float = 3.0
    coil_a: float = 3.0
    step_a: float = 1.0
    free_run: bool = False
    disabled: bool = False
    coil_dead: bool = False

    def release_load(self) -> None:
        self.log.append("release")
        self.free_run = True

    def load_free_running(self) -> bool:
        return self.free_run

    def brake_current_a(self) -> float:
        return self.brake_a

    def coil_current_a(self) -> float:
        return math.nan if self.coil_dead else self.coil_a

    def disable_drive(self) -> None:
        self.log.append("disable")
        self.disabled = True

    def drive_disabled(self) -> bool:
        return self.disabled

    def wait_tick(self) -> None:
        self.t += 0.01
        if self.free_run:
            self.brake_a = max(0.0, self.brake_a - self.step_a)
            self.coil_a = max(0.0, self.coil_a - self.step_a)

    def bench_time_s(self) -> float:
        return self.t


def test_the_load_is_released_and_confirmed_before_the_drive_is_disabled() -> None:
    target, events = Target(), []
    result = run_safe_sequence(target, LIMITS, lambda level, m: events.append(m))
    assert result.completed
    assert target.log == ["release"] * 4 + ["disable"]  # 3 A falling 1 A a tick
    assert [s.name for s in result.steps] == ["release load", "disable drive"]
    assert result.steps[0].attempts == 4 and result.steps[1].attempts == 1
    assert [e for e in events if not e.endswith(" s")] == [
        "safe sequence: release load", "safe sequence: disable drive"]


def test_the_release_needs_both_measurements_and_the_drive_is_disabled_anyway() -> None:
    """A brake monitor that says nothing cannot confirm the release: its step times out, the
    drive is still disabled after it."""
    target = Target(coil_dead=True)
    result = run_safe_sequence(target, LIMITS, lambda level, m: None)
    assert not result.completed and result.unconfirmed == ["release load"]
    assert result.steps[0].elapsed_s == pytest.approx(LIMITS.release_timeout_s, abs=0.011)
    assert target.log[-1] == "disable" and target.log.count("disable") == 1
    assert result.steps[1].confirmed


class Clock:
    kind = "virtual"

    def wait_for(self, tick: int) -> float:
        return 0.0

    def elapsed_s(self) -> float:
        return 0.0


def _bench_target(ramp_s: float) -> tuple[BenchSafeTarget, FakeBackend, LoopState]:
    backend = FakeBackend()
    backend.load_controller.beat = backend.brake_monitor.beat = 1
    state = LoopState(tick=100, drive_enabled_command=True, speed_reference_rad_s=100.0)
    schedule = SimpleNamespace(period_s=0.01, time_of=lambda tick: tick * 0.01)
    poller = InstrumentPoller(backend, RunRecord(None), PollPlan.standard(), 0.01,  # type: ignore[arg-type]
                              setpoint_a=lambda: 0.0,
                              bench_time_s=lambda: schedule.time_of(state.tick))
    pi = TorquePi(period_s=0.01, kp_a_per_nm=0.01, ki_a_per_nm_s=0.1, max_current_a=5.0,
                  rate_limit_a_s=100.0)
    pi.command_a = 2.0
    target = BenchSafeTarget(backend, poller, RunRecord(None), Clock(), schedule,  # type: ignore[arg-type]
                             pi, state, ramp_s=ramp_s, released_a=LIMITS.released_current_a)
    return target, backend, state


def test_the_bench_is_ramped_to_free_run_then_the_drive_disabled() -> None:
    target, backend, state = _bench_target(ramp_s=0.05)
    result = run_safe_sequence(target, LIMITS, lambda level, m: None)
    assert result.completed, result
    modes = backend.load_controller.commands
    currents = [a for mode, a in modes if mode == LoadMode.CURRENT]
    assert currents == sorted(currents, reverse=True) and currents[0] == pytest.approx(2.0)
    assert len(currents) == 5  # 0.05 s at 0.01 s a tick
    assert modes[-1] == (LoadMode.FREE_RUN, 0.0)
    free_run = next(i for i, c in enumerate(backend.log) if "FREE_RUN" in c)
    disable = backend.log.index("drive.command False")
    assert free_run < disable
    # the release confirmed by both instruments after the free-run, before the disable
    between = backend.log[free_run:disable]
    assert "load.read_status" in between and "brake.read" in between
    # while releasing, the drive keeps its heartbeat at the speed in force; then off
    enabled = [c for c in backend.drive.commands if c[0]]
    assert enabled and all(speed == 100.0 for _, speed in enabled)
    assert backend.drive.commands[-1] == (False, 0.0) and not state.drive_enabled_command
    # the drive's frames are taken in before the first disable: only a later one confirms it
    assert backend.log[disable - 1] == "drive.poll"


def test_a_drive_that_stays_enabled_is_not_confirmed_disabled() -> None:
    target, backend, _ = _bench_target(ramp_s=0.0)
    backend.drive.disabled_on_command = False
    result = run_safe_sequence(target, LIMITS, lambda level, m: None)
    assert result.steps[0].confirmed and not result.steps[1].confirmed
    assert result.unconfirmed == ["disable drive"]
