"""The two scenarios of §6.2 and their metrics: RMS and peak growth, PSD, ride comfort (ISO 2631-1
Wk), road holding, and the JSON shape shared with ``bench replay``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sim.comfort import weighted_rms, weighting_response
from sim.quarter_car import (
    SIGNALS,
    QuarterCarParams,
    QuarterCarResponse,
    frequency_response,
    simulate,
)
from sim.road import iso8608
from sim.vibration import (
    RoadSpec,
    acceleration_psd,
    compare,
    excitation_force,
    growth_pct,
    peak_growth_pct,
    road_holding,
    run_scenarios,
    torque_ripple,
    uniform_trace,
    window_peak,
)

TABLE2 = QuarterCarParams(m1=25.0, m2=200.0, m3=20.0, k1=190e3, c1=400.0, k2=18e3, c2=1600.0,
                          r=0.3)
DT = 1e-4
F_RIPPLE = 6 * 4 * 100.0 / (2 * math.pi)  # 6th electrical order at 100 rad/s, 4 pole pairs


def _step_torque(duration: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """A step-load-like trace: 100 Nm from 1.5 s with 5% of 6th-order ripple."""
    t = np.arange(0.0, duration + DT / 2, DT)
    te = np.where(t >= 1.5, 100.0, 0.0) * (1 + 0.05 * np.sin(2 * math.pi * F_RIPPLE * t))
    return t, te


def test_excitation_force_is_torque_over_radius() -> None:
    te = np.array([0.0, 100.0, 110.0])
    np.testing.assert_allclose(excitation_force(te, 0.3), te / 0.3)
    with pytest.raises(ValueError, match="dt"):
        excitation_force(te, 0.3, ripple_only=True)


def test_the_ripple_removes_the_load_step_and_keeps_the_fluctuation() -> None:
    t, te = _step_torque()
    ripple = torque_ripple(te, DT)
    expected = np.where(t >= 1.5, 5.0, 0.0) * np.sin(2 * math.pi * F_RIPPLE * t)
    away = np.abs(t - 1.5) > 0.03  # the step's own edge: half a window either side
    # 382 Hz is kept with gain 1 - sinc(f w) = 1.0003: the step and the level are gone; within
    # 4 % of the 5 Nm amplitude everywhere, the last half window (a partial mean) included
    np.testing.assert_allclose(ripple[away], expected[away], atol=0.04 * 5.0)
    np.testing.assert_allclose(ripple[away & (t < 2.97)], expected[away & (t < 2.97)], atol=0.05)
    np.testing.assert_allclose(excitation_force(te, 0.3, True, DT), ripple / 0.3)
    with pytest.raises(ValueError, match="dt > 0"):
        torque_ripple(te, 0.0)


def test_scenarios_share_the_road_and_differ_by_fe_alone() -> None:
    t, te = _step_torque()
    sc = run_scenarios(TABLE2, t, te, RoadSpec("B", 30.0, seed=4))
    _, zr = iso8608("B", 30.0, 3.0, DT, seed=4)
    np.testing.assert_array_equal(sc.without.zr, zr)
    np.testing.assert_array_equal(sc.with_ripple.zr, zr)
    assert np.all(sc.without.fe == 0.0)
    np.testing.assert_allclose(sc.with_ripple.fe, te / 0.3)
    alone = simulate(TABLE2, t, 0.0, te / 0.3)
    for name in SIGNALS:
        diff = sc.with_ripple.signal(name) - sc.without.signal(name)
        atol = 1e-9 * np.max(np.abs(sc.with_ripple.signal(name)))
        np.testing.assert_allclose(diff, alone.signal(name), rtol=0, atol=atol, err_msg=name)


def test_metrics_dict_has_the_replay_json_shape() -> None:
    t, te = _step_torque()
    report = compare(t, te, TABLE2, road="B", speed=30.0, seed=0)
    text = json.dumps(report, allow_nan=False)  # plain JSON, no NaN
    back = json.loads(text)
    assert set(back["signals"]) == set(SIGNALS)
    for entry in back["signals"].values():
        assert {"rms_without", "rms_with", "rms_growth_pct", "peak_growth_pct"} <= set(entry)
        assert set(entry["peak_growth_pct"]) == {"0.1", "1.7"}
    assert back["road"]["class"] == "B" and back["road"]["speed_m_s"] == 30.0
    assert {"without", "with", "static_load_n"} <= set(back["road_holding"])
    assert back["samples"] == t.size and back["dt_s"] == pytest.approx(DT)


def test_metrics_values_follow_their_definitions() -> None:
    t, te = _step_torque()
    sc = run_scenarios(TABLE2, t, te, RoadSpec("B", 30.0, seed=0))
    report = compare(t, te, TABLE2, road="B", speed=30.0, seed=0)
    ft0, ft1 = sc.without.ft, sc.with_ripple.ft
    entry = report["signals"]["ft"]
    assert entry["rms_without"] == pytest.approx(math.sqrt(np.mean(ft0**2)))
    assert entry["rms_with"] == pytest.approx(math.sqrt(np.mean(ft1**2)))
    assert entry["rms_growth_pct"] == pytest.approx(
        100 * (entry["rms_with"] / entry["rms_without"] - 1)
    )
    window = np.abs(t - 1.7) <= 0.1
    expected = 100 * (np.max(np.abs(ft1[window])) / np.max(np.abs(ft0[window])) - 1)
    assert entry["peak_growth_pct"]["1.7"] == pytest.approx(expected)
    # before the step (t < 1.5 s) the motor gives no force: no growth around 0.1 s
    assert entry["peak_growth_pct"]["0.1"] == pytest.approx(0.0, abs=1e-9)
    assert expected > 5.0  # the ripple and the step load the tyre


def test_same_inputs_same_report() -> None:
    t, te = _step_torque(2.0)
    assert compare(t, te, TABLE2, seed=3) == compare(t, te, TABLE2, seed=3)
    assert compare(t, te, TABLE2, seed=3) != compare(t, te, TABLE2, seed=4)


def test_constant_torque_with_ripple_only_changes_nothing() -> None:
    t = np.arange(0.0, 1.0, DT)
    report = compare(t, np.full(t.size, 100.0), TABLE2, ripple_only=True)
    for name in SIGNALS:
        assert report["signals"][name]["rms_growth_pct"] == pytest.approx(0.0, abs=1e-9)


def test_growth_and_windows_edge_cases() -> None:
    t = np.arange(0.0, 1.0, 0.01)
    assert window_peak(t, np.sin(t), 5.0, 0.1) is None  # window outside the trace
    assert growth_pct(0.0, 1.0) is None and growth_pct(None, 1.0) is None
    assert growth_pct(2.0, 3.0) == pytest.approx(50.0)
    y = np.ones_like(t)
    assert peak_growth_pct(t, y, 2 * y, (0.5, 3.0), 0.1) == {"0.5": 100.0, "3": None}


def test_nonuniform_trace_is_resampled_and_bad_traces_refused() -> None:
    t = np.array([0.0, 0.1, 0.2, 0.31, 0.4])
    tu, vu, resampled = uniform_trace(t, 10 * t)
    assert resampled and np.allclose(np.diff(tu), 0.1) and np.allclose(vu, 10 * tu)
    with pytest.raises(ValueError, match="strictly increasing"):
        uniform_trace(np.array([0.0, 0.1, 0.1]), np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        uniform_trace(np.array([0.0, 0.1]), np.array([1.0, np.nan]))
    with pytest.raises(ValueError, match="at least 2"):
        uniform_trace(np.array([0.0]), np.array([1.0]))


# ISO 2631-1:1997 Table 3, Wk (x 1000) at the one-third-octave centre frequencies.
WK_TABLE = {0.5: 418, 1.0: 482, 2.0: 531, 4.0: 967, 6.3: 1054, 8.0: 1036, 16.0: 768, 31.5: 405,
            80.0: 132}


def test_wk_weighting_matches_the_iso_table() -> None:
    f = np.array(list(WK_TABLE))
    gain = np.abs(weighting_response(f))
    np.testing.assert_allclose(gain, np.array(list(WK_TABLE.values())) / 1000, rtol=5e-3)


def test_weighted_rms_of_a_sine_is_wk_times_rms() -> None:
    t = np.arange(0.0, 10.0, 1e-3)
    a = 2.0 * np.sin(2 * math.pi * 4.0 * t)
    assert weighted_rms(a, 1e-3) == pytest.approx(0.967 * 2.0 / math.sqrt(2), rel=5e-3)


def test_acceleration_psd_shows_the_ripple_order_and_the_wheel_hop() -> None:
    t = np.arange(0.0, 8.0, DT)
    te = 100.0 + 5.0 * np.sin(2 * math.pi * F_RIPPLE * t)
    sc = run_scenarios(TABLE2, t, te, RoadSpec("B", 30.0, seed=1), ripple_only=True)
    f, p_with = acceleration_psd(sc.with_ripple)["z1dd"]
    _, p_without = acceleration_psd(sc.without)["z1dd"]
    # the 382 Hz line carries the power of the analytic response, |H|^2 (kept 5 Nm / r)^2 / 2,
    # the ripple's own gain 1 - sinc(f w) over its 501-sample (50.1 ms) window included
    line = np.abs(f - F_RIPPLE) <= 3.0
    power = np.trapezoid(p_with[line] - p_without[line], f[line])
    gain = abs(frequency_response(TABLE2, F_RIPPLE, "fe")["z1dd"][0])
    kept = 5.0 * (1.0 - np.sinc(F_RIPPLE * 501 * DT))
    assert power == pytest.approx((gain * kept / 0.3) ** 2 / 2, rel=0.05)
    # without the motor force the wheel acceleration peaks around the wheel-hop mode (10.5 Hz)
    assert 5.0 < f[1:][np.argmax(p_without[1:])] < 20.0
    # Parseval: the PSD integrates to the variance
    assert np.trapezoid(p_with, f) == pytest.approx(np.var(sc.with_ripple.z1dd), rel=0.05)


def test_road_holding_counts_unloaded_samples() -> None:
    static = TABLE2.static_wheel_load_n
    t = np.arange(0.0, 1.0, 0.001)
    ft = 1.5 * static * np.sin(2 * math.pi * 5.0 * t)  # above static for 1/2 - asin(2/3)/pi
    z = np.zeros_like(t)
    resp = QuarterCarResponse(t=t, zr=z, fe=z, z1=z, z2=z, z1d=z, z2d=z, z1dd=z, z2dd=z, ft=ft,
                              fn=z)
    rh = road_holding(resp, TABLE2)
    assert rh["unloaded_fraction"] == pytest.approx(0.5 - math.asin(2 / 3) / math.pi, abs=0.005)
    assert rh["ft_std_over_static"] == pytest.approx(1.5 / math.sqrt(2), rel=1e-3)
    assert rh["min_wheel_load_n"] == pytest.approx(-0.5 * static, rel=1e-3)
