"""Protocol schedules on the tick grid, and acceptance checks with their limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.config import DEFAULT_BENCH_CONFIG, load_config, protocol_config_path
from bench.config.sections import ProtocolSection
from bench.errors import ConfigError
from bench.protocols import PROTOCOLS, Trace, all_passed, build_protocol, ticks_at
from bench.protocols.base import Measured
from bench.protocols.checks import CheckResult, within_pct


def _trace(protocol, torque_of_ref, speed=100.0, noise=0.0, seed=0) -> Trace:
    """A run's record: the torque follows the reference through ``torque_of_ref``."""
    rng = np.random.default_rng(seed)
    n = protocol.schedule.duration_ticks
    t = np.arange(n) / protocol.schedule.tick_hz
    ref = protocol.schedule.load_references_nm()
    torque = torque_of_ref(ref) + noise * rng.standard_normal(n)
    return Trace.from_columns(t, torque, np.full(n, speed), ref, np.full(n, 40.0))


@pytest.mark.parametrize("tick_hz", [100.0, 70.0, 333.0, 1000.0])
def test_step_lands_on_its_tick_at_any_rate(tick_hz: float) -> None:
    p = build_protocol("step-load", ProtocolSection(), tick_hz)
    step = p.step_tick
    assert step == round(1.5 * tick_hz)
    assert abs(p.step_time_s - 1.5) <= 0.5 / tick_hz
    assert p.schedule.load_reference_nm(step - 1) == 0.0
    assert p.schedule.load_reference_nm(step) == 100.0
    assert p.schedule.duration_ticks == round(5.0 * tick_hz)
    assert [e.tick for e in p.schedule.events] == [step]


def test_float_accumulated_time_would_miss_the_step_but_the_tick_count_does_not() -> None:
    t = 0.0
    for _ in range(150):
        t += 0.01
    assert t != 1.5  # the pitfall: 1.5000000000000013 or similar
    assert ticks_at(1.5, 100.0) == 150
    p = build_protocol("step-load", ProtocolSection(), 100.0)
    assert p.schedule.time_of(150) == 1.5


def test_load_sweep_levels_and_duration() -> None:
    s = ProtocolSection(name="load-sweep", load_levels_nm=(20.0, 40.0, 60.0), level_duration_s=1.5)
    p = build_protocol("load-sweep", s, 100.0)
    assert p.schedule.duration_ticks == 150 + 3 * 150
    assert [p.schedule.load_reference_nm(k) for k in (149, 150, 299, 300, 450, 599)] == [
        0.0, 20.0, 20.0, 40.0, 60.0, 60.0]
    assert len(p.schedule.events) == 3


def test_ramp_reference_rises_at_the_configured_rate() -> None:
    s = ProtocolSection(name="ramp", load_torque_nm=80.0, ramp_rate_nm_s=40.0, step_time_s=1.0)
    p = build_protocol("ramp", s, 100.0)
    ref = p.schedule.load_references_nm()
    assert ref[99] == 0.0 and ref[100] == 0.0
    assert ref[150] == pytest.approx(20.0)
    assert np.diff(ref[100:300]) == pytest.approx(np.full(199, 0.4))
    assert ref[300:].min() == ref[300:].max() == 80.0
    assert p.ramp_end_s == 3.0


def test_step_load_passes_on_a_tracked_load_and_fails_on_a_3pct_error() -> None:
    p = build_protocol("step-load", ProtocolSection(), 100.0)
    good = p.acceptance(_trace(p, lambda ref: ref + 2.0 * (ref == 0), noise=1.0))
    assert all_passed(good), [r.line() for r in good]
    assert [r.name for r in good] == ["loaded_torque_mean", "loaded_speed_mean"]
    assert good[0].low == 98.0 and good[0].high == 102.0
    bad = p.acceptance(_trace(p, lambda ref: ref * 0.97))
    assert not bad[0].passed and bad[1].passed
    slow = p.acceptance(_trace(p, lambda ref: ref, speed=97.0))
    assert slow[0].passed and not slow[1].passed


def test_step_load_metrics_are_the_analysis_keys() -> None:
    p = build_protocol("step-load", ProtocolSection(), 100.0)
    m = p.metrics(_trace(p, lambda ref: ref))
    assert m["loaded"]["torque_mean_nm"] == pytest.approx(100.0)
    assert m["step_time_s"] == 1.5
    assert set(m) >= {"no_load", "loaded", "speed_rise_time_s", "point_a", "point_b"}


def test_load_sweep_ripple_must_rise_with_load() -> None:
    s = ProtocolSection(name="load-sweep", level_duration_s=1.5)
    p = build_protocol("load-sweep", s, 100.0)
    n = p.schedule.duration_ticks
    wobble = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    rising = _trace(p, lambda ref: ref + 0.05 * ref * wobble)
    results = p.acceptance(rising)
    assert all_passed(results), [r.line() for r in results]
    assert p.metrics(rising)["ripple_slope_nm_per_nm"] == pytest.approx(0.1, rel=1e-6)
    falling = _trace(p, lambda ref: ref + (5.0 - 0.04 * ref) * wobble)
    verdict = {r.name: r.passed for r in p.acceptance(falling)}
    assert verdict["torque_ripple_rises_with_load"] is False


def test_ramp_tracking_check_catches_a_lagging_load() -> None:
    s = ProtocolSection(name="ramp", ramp_rate_nm_s=50.0, tracking_tolerance_nm=3.0)
    p = build_protocol("ramp", s, 100.0)
    assert all_passed(p.acceptance(_trace(p, lambda ref: ref)))
    lagging = p.acceptance(_trace(p, lambda ref: np.concatenate([np.zeros(20), ref[:-20]])))
    assert [r.name for r in lagging if not r.passed] == ["ramp_tracking_error_rms"]


def test_hold_drift_check() -> None:
    s = ProtocolSection(name="hold", duration_s=10.0, step_time_s=1.0)
    p = build_protocol("hold", s, 100.0)
    assert all_passed(p.acceptance(_trace(p, lambda ref: ref)))
    n = p.schedule.duration_ticks
    t = np.arange(n) / 100.0
    drifting = p.acceptance(_trace(p, lambda ref: ref * (1 + 0.1 * (t - 7.0) / 10.0)))
    assert [r.name for r in drifting if not r.passed] == ["torque_drift"]


def test_missing_samples_are_skipped_and_no_samples_fail() -> None:
    p = build_protocol("step-load", ProtocolSection(), 100.0)
    tr = _trace(p, lambda ref: ref)
    tr.torque_nm[::3] = np.nan
    assert all_passed(p.acceptance(tr))
    tr.torque_nm[:] = np.nan
    results = p.acceptance(tr)
    assert not any(r.passed for r in results) and math.isnan(results[0].value)


def test_check_result_line_and_dict() -> None:
    r = within_pct("loaded_torque_mean", 100.5, 100.0, 2.0, "Nm")
    assert r.line() == "PASS loaded_torque_mean 100.5 Nm in [98, 102]"
    assert r.as_dict()["passed"] is True
    assert not CheckResult("x", math.nan, 0.0, 1.0, "").passed
    assert not all_passed([])


def test_bad_schedules_name_the_key() -> None:
    with pytest.raises(ConfigError, match=r"protocol\.step_time_s"):
        build_protocol("step-load", ProtocolSection(step_time_s=6.0), 100.0)
    with pytest.raises(ConfigError, match=r"protocol\.duration_s"):
        build_protocol("hold", ProtocolSection(duration_s=0.001), 100.0)
    with pytest.raises(ConfigError, match="unknown protocol"):
        build_protocol("spin", ProtocolSection(), 100.0)


@pytest.mark.parametrize("name", sorted(PROTOCOLS))
def test_every_shipped_protocol_file_loads_and_builds(name: str) -> None:
    loaded = load_config([DEFAULT_BENCH_CONFIG, protocol_config_path(name)])
    protocol = loaded.config.protocol
    assert protocol is not None and protocol.name == name
    p = build_protocol(name, protocol, loaded.config.bench.tick_hz, bench=loaded.config)
    if p.schedule.segments:  # a schedule's protocol: its load changes inside the run
        assert p.schedule.duration_ticks > p.step_tick > 0
    else:  # a protocol of its own setpoints (efficiency-map): it has a first one
        assert p.schedule.duration_ticks > 1
        assert p.setpoints(0, Measured(0.0)) is not None


def test_negative_level_is_refused() -> None:
    with pytest.raises(ValueError, match="load_levels_nm"):
        ProtocolSection(load_levels_nm=(10.0, -5.0))


def test_coast_down_disables_the_drive_at_the_release_and_refuses_a_late_one() -> None:
    from bench.config.sections import ProtocolSection
    from bench.errors import ConfigError
    from bench.protocols import build_protocol

    settings = ProtocolSection(name="coast-down", step_time_s=1.5, duration_s=2.5)
    schedule = build_protocol("coast-down", settings, 100.0).schedule
    assert schedule.drive_enabled(149) and not schedule.drive_enabled(150)
    assert schedule.load_reference_nm(200) == 0.0 and schedule.peak_load_nm() == 0.0
    late = ProtocolSection(name="coast-down", step_time_s=3.0, duration_s=2.5)
    with pytest.raises(ConfigError, match=r"protocol\.step_time_s"):
        build_protocol("coast-down", late, 100.0)


def test_brake_map_ramps_the_current_up_and_down_open_loop() -> None:
    from bench.config.sections import ProtocolSection
    from bench.protocols import build_protocol

    settings = ProtocolSection(name="brake-map", speed_reference_rad_s=30.0, step_time_s=1.0,
                               brake_current_max_a=1.2, current_ramp_a_s=0.25, duration_s=11.0)
    schedule = build_protocol("brake-map", settings, 100.0).schedule
    assert schedule.current_segments and schedule.drive_enabled(1000)
    assert schedule.load_reference_nm(100) == 0.0
    assert schedule.load_reference_nm(580) == pytest.approx(1.2)  # the top at 1 s + 4.8 s
    assert schedule.load_reference_nm(340) == pytest.approx(0.6)
    assert schedule.load_reference_nm(820) == pytest.approx(0.6)
    assert schedule.peak_load_nm() == 0.0  # amperes, not a torque the limits judge
