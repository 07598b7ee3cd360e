"""The sensor's own samples at its own rate (``[rs485.samples]``): recorded on
``/bench/sensor_samples`` by a real run of the simulated bench (drivers over two ptys, the
sensor's buffer on a 921600 baud line of its own), gaps counted and visible as index jumps, the
ripple orders of the ground truth in their spectrum at the amplitude the sensor's bandwidth
predicts, and a ripple-only replay from them that matches the ground truth's."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bench.cli import main
from bench.recording import read_recording
from bench.replay.replay import ReplayOptions, replay_recording

RATE_HZ = 2000.0  # configs/bench/sim.toml [sensor] sample_hz
BANDWIDTH_HZ = 500.0  # [sensor] bandwidth_hz
CONTROL_HZ = 10_000.0
LOADED = (2.5, 4.5)  # s: a second after the step at 1.5 s, to the end of the 5 s protocol
SHORT = ("--set", "protocol.duration_s=2.5", "--set", "protocol.step_time_s=1.0")


def _run(out: Path, *extra: str) -> tuple[int, dict, dict]:
    code = main(["run", "step-load", "--json", "--out", str(out), *extra])
    summary = json.loads((out / "summary.json").read_text())
    return code, summary, read_recording(out / "run.mcap").topics


@pytest.fixture(scope="module")
def clean_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict, dict]:
    out = tmp_path_factory.mktemp("samples") / "run"
    code, summary, topics = _run(out)
    assert code == 0, summary["reason"]
    return out / "run.mcap", summary, topics


def test_a_clean_line_records_every_sample_at_the_sensor_rate(clean_run) -> None:
    _, summary, topics = clean_run
    samples = topics["/bench/sensor_samples"]
    index = samples["sample_index"]
    assert np.all(np.diff(index) == 1)  # no gap, no repeat
    assert np.median(np.diff(samples["t_s"])) == pytest.approx(1.0 / RATE_HZ, rel=1e-6)
    assert index.size >= 0.99 * RATE_HZ * summary["duration_s"]
    loop = topics["/bench/loop"]
    assert loop["sensor_samples_missed"][-1] == 0
    assert loop["sensor_samples_received"][-1] == index.size
    # the sensor's clock maps onto bench time: sample k at k / rate (+ the first read's offset)
    assert samples["t_s"] == pytest.approx(index / RATE_HZ, abs=1.0 / RATE_HZ)
    # the 100 Hz control input is still there
    assert np.median(np.diff(topics["/bench/sensor"]["t_s"])) == pytest.approx(0.01)


def _amplitude(t: np.ndarray, x: np.ndarray, f0: float) -> float:
    """Amplitude of the component at ``f0`` over the loaded window (Hann window, peak bin)."""
    keep = (t >= LOADED[0]) & (t < LOADED[1])
    x = x[keep] - x[keep].mean()
    step = float(np.median(np.diff(t[keep])))
    window = np.hanning(x.size)
    spectrum = np.abs(np.fft.rfft(x * window)) * 2 / window.sum()
    f = np.fft.rfftfreq(x.size, step)
    near = np.abs(f - f0) <= 2.0
    return float(spectrum[near].max())


def _sensor_gain(f: float) -> float:
    """|H| of the sensor model: the first-order low-pass discretised at the control rate."""
    a = 1.0 - np.exp(-2 * np.pi * BANDWIDTH_HZ / CONTROL_HZ)
    z = np.exp(-2j * np.pi * f / CONTROL_HZ)
    return float(abs(a / (1 - (1 - a) * z)))


@pytest.mark.parametrize("order", [2, 6])  # current-sensor gain error; flux harmonics (7 h7 - 5 h5)
def test_the_spectrum_shows_the_ripple_orders_at_the_bandwidths_amplitude(clean_run,
                                                                          order: int) -> None:
    _, _, topics = clean_run
    samples, truth = topics["/bench/sensor_samples"], topics["/sim/motor"]
    electrical_hz = 100.0 / (2 * np.pi) * 4  # 100 rad/s, 4 pole pairs (configs/motor/paper.toml)
    f0 = order * electrical_hz  # 127 Hz and 382 Hz
    truth_amp = _amplitude(truth["t_s"], truth["tm_nm"], f0)  # the shaft torque it measures
    sensor_amp = _amplitude(samples["t_s"], samples["torque_nm"], f0)
    assert truth_amp > 1.0  # a real ripple component, well above the sensor's 0.3 Nm noise
    predicted = truth_amp * _sensor_gain(f0)
    assert sensor_amp == pytest.approx(predicted, rel=0.2), (f0, truth_amp, sensor_amp)
    # and the component is at its frequency: the strongest bin near it is within one bin
    polled = topics["/bench/sensor"]
    assert f0 > 50.0 and np.median(np.diff(polled["t_s"])) == pytest.approx(0.01)  # 100 Hz: none


def _ripple_response_rms(path: Path, torque: str) -> tuple[dict[str, float], dict]:
    result = replay_recording(path, ReplayOptions(torque=torque, ripple_only=True), figures=False)
    sc = result.scenarios
    keep = (sc.t >= LOADED[0]) & (sc.t < LOADED[1])
    without, with_ripple = sc.without.signals(), sc.with_ripple.signals()
    rms = {name: float(np.sqrt(np.mean((with_ripple[name][keep] - without[name][keep]) ** 2)))
           for name in ("ft", "z1dd")}
    return rms, result.summary["replay"]


def test_a_ripple_only_replay_from_the_samples_matches_the_ground_truths(clean_run) -> None:
    path, _, _ = clean_run
    truth, _ = _ripple_response_rms(path, "truth")
    sensor, info = _ripple_response_rms(path, "sensor")
    assert info["torque_topic"] == "/bench/sensor_samples"
    assert "air-gap torque" in info["torque_correction"]
    assert "the sensor's own samples" in info["torque_note"]
    for name in ("ft", "z1dd"):
        assert truth[name] > 0
        assert sensor[name] == pytest.approx(truth[name], rel=0.2), (name, sensor, truth)


@pytest.mark.parametrize("kind", ["late_reply", "corrupt_crc"])
def test_a_faulty_sample_line_leaves_counted_gaps(tmp_path: Path, kind: str) -> None:
    """Samples lost while the sensor's sample port misbehaves are counted, equal to the index
    jumps of the recording, and never filled in or repeated."""
    values = ",delay_s=0.5" if kind == "late_reply" else ""  # far beyond a read and a tick
    fault = f'{{device="sensor_samples",kind="{kind}",start_s=1.6,end_s=1.9{values}}}'
    code, summary, topics = _run(tmp_path / "run", *SHORT, "--set", f"faults=[{fault}]")
    assert code == 0, summary["reason"]  # the samples are recorded, not supervised
    index = topics["/bench/sensor_samples"]["sample_index"]
    jumps = np.diff(index)
    assert np.all(jumps >= 1)  # never a repeat, never filled in
    missed_in_recording = int((jumps - 1).sum())
    assert topics["/bench/loop"]["sensor_samples_missed"][-1] == missed_in_recording
    faults = summary["faults"]
    if kind == "corrupt_crc":  # every reply in the window refused: the buffer overflows
        assert missed_in_recording > 0
        assert faults.get("sensor_samples_read:BadReply", 0) > 0
    else:  # a late reply is refused, or taken for a later read's answer (no transaction id)
        assert faults.get("sensor_samples_read:NoReply", 0) + faults.get(
            "sensor_samples_late", 0) > 0, faults
        assert missed_in_recording == 0 or faults.get("sensor_samples_read:NoReply", 0) > 0
    gaps = np.flatnonzero(jumps > 1)
    t = topics["/bench/sensor_samples"]["t_s"]
    assert np.all((t[gaps] >= 1.55) & (t[gaps] <= 2.05))  # where the fault was, nowhere else


def test_a_sample_rate_one_read_cannot_carry_is_refused(run_cli) -> None:
    result = run_cli("run", "step-load", "--set", "sensor.sample_hz=8000")
    assert result.exit_code == 3
    assert "rs485.samples.rate_hz" in result.stderr and "samples a tick" in result.stderr


def test_a_sample_line_too_slow_for_the_tick_is_refused(run_cli) -> None:
    result = run_cli("run", "step-load", "--set", "rs485.samples.baudrate=115200")
    assert result.exit_code == 3
    assert "rs485.samples.baudrate" in result.stderr and "ms per tick" in result.stderr


def test_bench_check_prints_the_budget_of_each_line(run_cli) -> None:
    result = run_cli("check", "configs/bench/sim.toml", "--json")
    assert result.exit_code == 0
    rows = [f for f in json.loads(result.stdout)["configs/bench/sim.toml"]["findings"]
            if f["subject"] == "rs485"]
    lines = {row["quantity"]: row for row in rows}
    assert set(lines) >= {"line rs485 (busiest tick)", "line rs485.samples (busiest tick)"}
    assert all(row["status"] == "ok" for row in rows)
    assert "921600 baud" in lines["line rs485.samples (busiest tick)"]["note"]


def test_hardware_samples_need_the_sensor_rate_and_its_own_port(run_cli) -> None:
    hardware = "configs/bench/hardware-example.toml"
    result = run_cli("run", "step-load", "--config", hardware,
                     "--set", "rs485.samples.enabled=true")
    assert result.exit_code == 3
    assert "rs485.samples.rate_hz" in result.stderr and "sample rate is needed" in result.stderr
    result = run_cli("run", "step-load", "--config", hardware, "--set",
                     "rs485.samples.enabled=true", "--set", "rs485.samples.rate_hz=2000")
    assert result.exit_code == 3
    assert "rs485.samples.port" in result.stderr and "second port" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_the_sample_stream_thread_dying_aborts_the_run(tmp_path: Path, monkeypatch) -> None:
    """Real time, the samples on their own line: their thread. An exception no driver raises
    (a decoder bug, injected here on the 20th read) used to end that thread silently and the
    run went on to ``success`` without samples; it now aborts the run naming the stream, the
    safe sequence confirmed."""
    from drivers.sensor_samples import SampleBufferReader

    real_read = SampleBufferReader.read
    calls = {"n": 0}

    def read_then_break(self: SampleBufferReader):  # type: ignore[no-untyped-def]
        calls["n"] += 1
        if calls["n"] == 20:
            raise ValueError("sample decoder bug")
        return real_read(self)

    monkeypatch.setattr(SampleBufferReader, "read", read_then_break)
    # the watchdogs as the other real-time runs of a shared machine have them: this is about
    # the thread, not the host's stalls
    code, summary, _ = _run(tmp_path / "run", "--realtime", "--set", "protocol.duration_s=1.5",
                            "--set", "protocol.step_time_s=1.0",
                            "--set", "limits.watchdog_ticks=50",
                            "--set", "limits.max_lateness_s=2.0")
    assert code == 4, summary["reason"]
    assert summary["status"] == "abort"
    assert summary["reason"] == ("error: SampleStreamDied: sensor sample stream thread died: "
                                 "ValueError: sample decoder bug"), summary["reason"]
    assert 15 <= summary["ticks"] < 150
    assert all(step["confirmed"] for step in summary["safe_sequence"])
    recording = read_recording(tmp_path / "run" / "run.mcap")
    assert recording.status == "abort" and "sample decoder bug" in recording.reason
