"""End to end: ``bench run step-load`` on the simulated bench (drivers over a real pty and a
python-can bus), read back by the plain ``mcap`` reader, not only by ours."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from bench.cli import main
from bench.recording import read_recording

TICK_S = 0.01


def _independent_read(path: Path) -> tuple[dict[str, dict[str, np.ndarray]], list[str]]:
    """Every topic's fields and the event messages, through mcap + mcap-protobuf only."""
    columns: dict[str, dict[str, list[float]]] = {}
    events: list[str] = []
    with path.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, proto in reader.iter_decoded_messages(
            topics=["/bench/sensor", "/bench/control", "/bench/events"], log_time_order=True
        ):
            if channel.topic == "/bench/events":
                events.append(proto.message)
                continue
            topic = columns.setdefault(channel.topic, {})
            for field in proto.DESCRIPTOR.fields:
                topic.setdefault(field.name, []).append(getattr(proto, field.name))
    arrays = {t: {k: np.asarray(v) for k, v in f.items()} for t, f in columns.items()}
    return arrays, events


@pytest.fixture(scope="module")
def step_load_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path]:
    out = tmp_path_factory.mktemp("run") / "step-load"
    code = main(["run", "step-load", "--out", str(out), "--json"])
    return code, out


def test_the_default_run_passes_its_acceptance_checks(step_load_run) -> None:
    code, out = step_load_run
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0, summary["reason"]
    assert summary["status"] == "success" and summary["passed"] is True
    assert [c["name"] for c in summary["acceptance"]] == ["loaded_torque_mean",
                                                          "loaded_speed_mean"]
    assert all(c["passed"] for c in summary["acceptance"])
    assert summary["clock"] == "virtual" and summary["backend"] == "sim"
    assert summary["ticks"] == 500 and summary["step_tick"] == 150
    assert summary["bus"]["sensor"]["transactions"] >= 500
    assert summary["bus"]["sensor"]["failures"] == 0
    assert summary["faults"] == {}  # nothing failed, nothing stale, no drive frame missed
    assert summary["metrics"]["loaded"]["torque_mean_nm"] == pytest.approx(100.0, abs=2.0)


def test_recording_shows_the_step_at_1_5_s_within_one_tick(step_load_run) -> None:
    _, out = step_load_run
    topics, _ = _independent_read(out / "run.mcap")
    control, sensor = topics["/bench/control"], topics["/bench/sensor"]
    loaded_ref = control["t_s"][control["load_reference_nm"] > 0]
    assert loaded_ref[0] == pytest.approx(1.5, abs=1e-9)
    no_load = sensor["torque_nm"][(sensor["t_s"] >= 1.0) & (sensor["t_s"] < 1.5)].mean()
    assert no_load == pytest.approx(2.0, abs=1.0)  # the bench's drag, as the paper measured
    rising = sensor["t_s"][sensor["torque_nm"] > no_load + 20.0]
    assert 1.5 <= rising[0] <= 1.5 + TICK_S + 1e-9


def test_loaded_torque_mean_from_the_recording(step_load_run) -> None:
    _, out = step_load_run
    topics, _ = _independent_read(out / "run.mcap")
    sensor = topics["/bench/sensor"]
    loaded = (sensor["t_s"] >= 2.5) & (sensor["t_s"] < 5.0)
    assert loaded.sum() == 250  # a fresh sample every tick
    assert sensor["torque_nm"][loaded].mean() == pytest.approx(100.0, abs=2.0)
    speed = sensor["speed_rad_s"][loaded].mean()
    assert speed == pytest.approx(100.0, rel=0.02)


def test_events_show_the_step_and_the_safe_sequence_in_order(step_load_run) -> None:
    _, out = step_load_run
    _, events = _independent_read(out / "run.mcap")
    order = [
        "load step to 100 Nm",
        "loop ended after 500 ticks: completed",
        "safe sequence: release load",
        "safe sequence: release load: done",
        "safe sequence: disable drive",
        "safe sequence: disable drive: done",
        "acceptance: PASS loaded_torque_mean",
        "run ended: success",
    ]
    positions = [next(i for i, e in enumerate(events) if e.startswith(o)) for o in order]
    assert positions == sorted(positions)


def test_our_reader_agrees_and_ground_truth_is_recorded(step_load_run) -> None:
    _, out = step_load_run
    recording = read_recording(out / "run.mcap")
    assert recording.status == "success" and not recording.recovered
    assert recording.run is not None and recording.run.clock == "virtual"
    assert "[protocol]" in recording.run.config_toml
    truth = recording["/sim/motor"]
    assert truth["t_s"].size >= 50_000  # 10 kHz for 5 s (and the safe sequence after it)
    steps = np.diff(truth["t_s"][:1000])
    assert steps == pytest.approx(np.full(999, 1e-4))
    for topic in ("/bench/load_controller", "/bench/brake", "/bench/motor", "/bench/loop"):
        assert recording[topic]["t_s"].size > 100, topic


def test_loop_topic_carries_per_device_bus_statistics(step_load_run) -> None:
    """/bench/loop: the summed rs485_* counters and, per instrument, its own counters and
    latency percentiles, plus the CAN frames, every tick; the closing message after the safe
    sequence equals summary.json."""
    _, out = step_load_run
    everything = read_recording(out / "run.mcap")["/bench/loop"]
    summary = json.loads((out / "summary.json").read_text())
    bus = summary["bus"]
    assert list(everything["closing"]) == [0.0] * 500 + [1.0]
    closing = {key: values[-1] for key, values in everything.items()}
    for device in ("sensor", "load_controller", "brake_monitor"):
        for key in ("transactions", "retries", "timeouts", "crc_errors", "exceptions",
                    "failures"):
            assert closing[f"{device}_{key}"] == bus[device][key], (device, key)
    assert closing["can_frames_sent"] == bus["can"]["commands_sent"]
    assert closing["faults_counted"] == sum(summary["faults"].values())
    loop = {key: values[:-1] for key, values in everything.items()}  # the ticks
    devices = ("sensor", "load_controller", "brake_monitor")
    for device in devices:
        for key in ("transactions", "retries", "timeouts", "crc_errors", "exceptions",
                    "failures", "latency_p50_s", "latency_p99_s"):
            assert f"{device}_{key}" in loop, (device, key)
        assert np.all(np.diff(loop[f"{device}_transactions"]) >= 0)
        assert loop[f"{device}_transactions"][-1] <= bus[device]["transactions"]
        assert loop[f"{device}_crc_errors"][-1] == 0  # no fault configured
        p50, p99 = loop[f"{device}_latency_p50_s"][-1], loop[f"{device}_latency_p99_s"][-1]
        assert 0 < p50 <= p99 < 0.1, (device, p50, p99)
    sensor = loop["sensor_transactions"]
    assert sensor[-1] - sensor[0] == loop["tick"][-1] - loop["tick"][0]  # one read a tick
    for key in ("transactions", "timeouts"):  # the summed fields stay the per-device sums
        total = sum(loop[f"{device}_{key}"] for device in devices)
        np.testing.assert_array_equal(loop[f"rs485_{key}"], total)
    assert np.all(np.diff(loop["can_frames_sent"]) == 1)  # one drive command a tick
    assert np.all(np.diff(loop["can_frames_received"]) >= 0)
    assert loop["can_frames_received"][-1] >= loop["tick"][-1]  # a status frame a tick or more


def test_same_seed_same_run(tmp_path: Path) -> None:
    """The virtual clock is deterministic: two short runs give identical sensor data."""
    args = ["run", "step-load", "--json", "--set", "protocol.duration_s=2.0",
            "--set", "protocol.step_time_s=0.5"]
    runs = []
    for name in ("a", "b"):
        assert main([*args, "--out", str(tmp_path / name)]) == 0
        runs.append(read_recording(tmp_path / name / "run.mcap")["/bench/sensor"])
    for field in ("t_s", "torque_nm", "speed_rad_s"):
        np.testing.assert_array_equal(runs[0][field], runs[1][field])


def test_view_save_holds_the_run_in_rerun(tmp_path: Path) -> None:
    """``--view save:FILE.rrd``: the same samples and events reach the Rerun recording."""
    from rerun.chunk import RrdReader

    rrd = tmp_path / "live.rrd"
    args = ["run", "step-load", "--json", "--out", str(tmp_path / "run"), "--view", f"save:{rrd}",
            "--set", "protocol.duration_s=2.0", "--set", "protocol.step_time_s=0.5"]
    assert main(args) == 0
    torque: list[float] = []
    texts: list[str] = []
    for chunk in RrdReader(rrd).stream():
        batch = chunk.to_record_batch()
        if chunk.entity_path == "/bench/sensor/torque_nm" and "Scalars:scalars" in \
                batch.schema.names:
            torque += batch.column("Scalars:scalars").flatten().to_pylist()
        if "TextLog:text" in batch.schema.names:
            texts += batch.column("TextLog:text").flatten().to_pylist()
    mcap_torque = read_recording(tmp_path / "run" / "run.mcap")["/bench/sensor"]["torque_nm"]
    np.testing.assert_allclose(sorted(torque), sorted(mcap_torque))
    assert "safe sequence: release load" in texts


def test_the_default_bench_shows_the_papers_measured_ripple(step_load_run) -> None:
    """§5: torque fluctuation about 10 % and speed fluctuation 2-3 % after the load, at the
    sensor, peak-to-peak over [step + 1 s, end] (the `bench analyze` loaded window)."""
    _, out = step_load_run
    loaded = json.loads((out / "summary.json").read_text())["metrics"]["loaded"]
    assert 9.0 <= loaded["torque_ripple_pct"] <= 11.0
    assert 2.0 <= loaded["speed_ripple_pct"] <= 3.0
