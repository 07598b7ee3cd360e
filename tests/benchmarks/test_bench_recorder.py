"""Recorder performance (``make bench``): throughput with both sinks at 10 kHz and 10 fields per
sample (required >= 100k samples/s), and the recorder's cost per 100 Hz bench tick, fed at
100 Hz on the wall clock (< 5 % of the tick, nothing dropped)."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import rerun as rr

from bench.recording import Recorder, RunInfo, read_recording

RATE_HZ = 10_000
TICK_HZ = 100
PER_TICK = RATE_HZ // TICK_HZ
FIELDS = tuple(f"field{i}_si" for i in range(10))


def record_throughput(tmp: Path, seconds: float, with_rerun: bool) -> float:
    """Write ``seconds`` of 10 kHz, 10-field samples in 100 Hz blocks; samples/s to finish."""
    stream = None
    if with_rerun:
        stream = rr.RecordingStream("iwm-bench-benchmark", recording_id=str(time.time_ns()))
        stream.save(tmp / "bench.rrd")
    run = RunInfo(protocol="benchmark", clock="virtual")
    ticks = int(seconds * TICK_HZ)
    base = np.arange(PER_TICK) / RATE_HZ
    started = time.perf_counter()
    recorder = Recorder(tmp / "bench.mcap", run=run, rerun=stream)
    for tick in range(ticks):
        t = tick / TICK_HZ + base
        recorder.write("/sim/motor", t, **{name: t * (i + 1) for i, name in enumerate(FIELDS)})
    recorder.finish("success")
    if stream is not None:
        stream.disconnect()
    return ticks * PER_TICK / (time.perf_counter() - started)


@pytest.mark.parametrize("sinks", ["mcap+rerun", "mcap"])
def test_throughput_at_10_khz_with_10_fields(
    benchmark: pytest.FixtureRequest, tmp_path: Path, sinks: str
) -> None:
    rates: list[float] = []
    benchmark.pedantic(
        lambda: rates.append(record_throughput(tmp_path, 10.0, sinks == "mcap+rerun")),
        rounds=3, iterations=1,
    )
    best = max(rates)
    benchmark.extra_info["samples_per_s"] = round(best)
    print(f"\n{sinks}: {best / 1e3:.0f}k samples/s (best of 3, 100k samples each)")
    assert read_recording(tmp_path / "bench.mcap")["/sim/motor"]["t_s"].size == 100_000
    assert best >= 100_000


def one_tick(recorder: Recorder, tick: int, block_t: np.ndarray) -> None:
    """What the bench writes per 100 Hz tick in simulation."""
    t = tick / TICK_HZ
    motor = block_t + t
    recorder.write("/sim/motor", motor, theta_rad=motor, omega_rad_s=motor, i_d_a=motor,
                   i_q_a=motor, u_d_v=motor, u_q_v=motor, te_nm=motor, tm_nm=motor)
    recorder.write("/sim/brake", motor[::10], current_a=1.0, torque_nm=2.0,
                   coil_temperature_c=30.0, water_out_c=25.0)
    recorder.write("/bench/sensor", t, torque_nm=1.0, speed_rad_s=2.0, speed_rpm=3.0,
                   power_w=4.0, sample_count=float(tick), status=0.0)
    recorder.write("/bench/control", t, load_reference_nm=100.0, speed_reference_rad_s=100.0,
                   current_command_a=1.0, error_nm=0.1, feed_forward_a=1.0, integral_a=0.0,
                   limited=0.0)
    recorder.write("/bench/loop", t, tick=float(tick), lateness_s=1e-5, duration_s=1e-3,
                   modbus_transactions=3.0, modbus_timeouts=0.0, modbus_crc_errors=0.0)
    if tick % 2 == 0:
        recorder.write("/bench/load_controller", t, brake_current_a=1.0,
                       measured_torque_nm=99.0, current_setpoint_a=1.0, status=0.0,
                       alarm_cause=0.0)
    else:
        recorder.write("/bench/brake", t, coil_current_a=1.0, coil_temperature_c=40.0,
                       water_inlet_c=20.0, water_outlet_c=22.0, water_flow_l_min=5.0, status=0.0)
    recorder.write("/bench/motor", t, speed_rad_s=100.0, torque_nm=100.0, i_d_a=0.0,
                   i_q_a=100.0, dc_bus_v=72.0, motor_temperature_c=40.0, fault_code=0.0,
                   state=2.0)


def paced(ticks: int) -> Iterator[int]:
    """Tick numbers at 100 Hz on the wall clock (each after a sleep to its deadline)."""
    deadline = time.perf_counter()
    for tick in range(ticks):
        deadline += 1.0 / TICK_HZ
        pause = deadline - time.perf_counter()
        if pause > 0:
            time.sleep(pause)
        yield tick


def paced_ticks(recorder: Recorder, ticks: int, block_t: np.ndarray) -> float:
    """``ticks`` at 100 Hz on the wall clock, as a real-time loop writes them; the wall time of
    the writes in the loop, per tick."""
    in_loop = 0.0
    for tick in paced(ticks):
        before = time.perf_counter()
        one_tick(recorder, tick, block_t)
        in_loop += time.perf_counter() - before
    return in_loop / ticks


def bare_pacing_cpu(ticks: int) -> float:
    """CPU time per tick of the same 100 Hz pacing with nothing written (not recorder cost)."""
    started = time.process_time()
    for _ in paced(ticks):
        pass
    return (time.process_time() - started) / ticks


def test_recorder_cost_per_100_hz_tick(benchmark: pytest.FixtureRequest, tmp_path: Path) -> None:
    """A real-time run's recorder, fed at 100 Hz on the wall clock as the bench feeds it (fed
    faster, a real-time recorder's file falls behind, a storage fault by design, and a benchmark
    of that would measure the fault). Required: the writes cost the loop under 5 % of the tick,
    and the file kept up (no storage fault). Reported beside it: the process CPU time of all
    recorder work (writes, both sinks' threads incl. Rerun's own encoder, the drain at finish),
    with both sinks and with the MCAP file alone, over the bare pacing loop's own CPU."""
    ticks = 1000  # 10 s of bench time, 10 s of wall time
    block_t = np.arange(PER_TICK) / RATE_HZ
    results: dict[str, list[tuple[float, float]]] = {"mcap+rerun": [], "mcap": []}

    def run(sinks: str) -> None:
        stream = None
        if sinks == "mcap+rerun":
            stream = rr.RecordingStream("iwm-bench-benchmark", recording_id=str(time.time_ns()))
            stream.save(tmp_path / "tick.rrd")
        cpu_started = time.process_time()
        recorder = Recorder(tmp_path / "tick.mcap", run=RunInfo(protocol="benchmark",
                                                                 clock="realtime"), rerun=stream)
        in_loop = paced_ticks(recorder, ticks, block_t)
        recorder.finish("success")
        if stream is not None:
            stream.disconnect()
        assert recorder.storage_fault is None, f"{sinks}: {recorder.storage_fault}"
        results[sinks].append((in_loop, (time.process_time() - cpu_started) / ticks))

    def rounds() -> None:
        for sinks in ("mcap+rerun", "mcap", "mcap+rerun"):
            run(sinks)

    floor_cpu = bare_pacing_cpu(ticks // 2)
    benchmark.pedantic(rounds, rounds=1, iterations=1)
    tick_s = 1.0 / TICK_HZ
    in_loop = min(r[0] for r in results["mcap+rerun"])
    cpu_both = min(r[1] for r in results["mcap+rerun"]) - floor_cpu
    cpu_mcap = min(r[1] for r in results["mcap"]) - floor_cpu
    benchmark.extra_info["in_loop_us_per_tick"] = round(in_loop * 1e6, 1)
    benchmark.extra_info["cpu_us_per_tick_both_sinks"] = round(cpu_both * 1e6, 1)
    benchmark.extra_info["cpu_us_per_tick_mcap"] = round(cpu_mcap * 1e6, 1)
    print(f"\nper 100 Hz tick, paced on the wall clock, nothing dropped: {in_loop * 1e6:.0f} us "
          f"in the loop ({in_loop / tick_s:.1%} of the tick; required < 5 %); all recorder work "
          f"{cpu_both * 1e6:.0f} us CPU with both sinks ({cpu_both / tick_s:.1%} of a core), "
          f"{cpu_mcap * 1e6:.0f} us with the MCAP file alone ({cpu_mcap / tick_s:.1%}); the bare "
          f"pacing loop's own {floor_cpu * 1e6:.0f} us taken off")
    assert in_loop < 0.05 * tick_s
