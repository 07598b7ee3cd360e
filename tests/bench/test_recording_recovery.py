"""Crash safety and bad input: a SIGKILLed writer's file is recovered (ours and Rerun's
recovering reader) to within 1 s of bench time; broken files give InputFileError (exit 3)."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import McapReader

from bench.errors import ExitCode, InputFileError
from bench.recording import Recorder, RecoveredRecordingWarning, RunInfo, read_recording

CHILD = r"""
import os, sys
import numpy as np
from bench.recording import Recorder, RunInfo
path = sys.argv[1]
rec = Recorder(path, run=RunInfo(protocol="step-load", clock="virtual", start_time_ns=10**18))
out = sys.stdout.fileno()
for tick in range(100_000):
    t = tick * 0.01 + np.arange(100) * 1e-4
    rec.write("/sim/motor", t, omega_rad_s=1000.0 * t, te_nm=-t)
    rec.write("/bench/sensor", tick * 0.01, torque_nm=tick * 1.0, speed_rad_s=2.0)
    os.write(out, f"{tick * 0.01 + 0.0099:.4f}\n".encode())
"""


def kill_writer_mid_run(path: Path, kill_after_s: float) -> float:
    """Run the writer, SIGKILL it once it reports ``kill_after_s``; the last bench time it wrote."""
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE, env=env
    )
    assert child.stdout is not None
    last = -1.0
    buffer = b""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and last < kill_after_s:
        ready, _, _ = select.select([child.stdout], [], [], 1.0)
        if ready:
            buffer += os.read(child.stdout.fileno(), 65536)
            *lines, buffer = buffer.split(b"\n")
            if lines:
                last = float(lines[-1])
        assert child.poll() is None, "writer died on its own"
    child.send_signal(signal.SIGKILL)
    child.wait()
    rest = buffer + child.stdout.read()  # ticks reported between our read and the kill
    lines = [line for line in rest.split(b"\n") if line]
    child.stdout.close()
    return float(lines[-1]) if lines else last


@pytest.fixture(scope="module")
def killed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, float]:
    path = tmp_path_factory.mktemp("kill") / "killed.mcap"
    return path, kill_writer_mid_run(path, kill_after_s=3.0)


def test_sigkilled_writer_loses_at_most_the_last_second(killed: tuple[Path, float]) -> None:
    path, reached_s = killed
    with pytest.warns(RecoveredRecordingWarning) as caught:
        rec = read_recording(path)
    assert any("no summary" in str(w.message) for w in caught)
    assert rec.recovered and rec.status == "incomplete"
    assert rec.run is not None and rec.run.protocol == "step-load"
    assert reached_s >= 3.0
    # every sample written at or before (reached - 1 s) is there, as a gap-free prefix
    for topic, period, field, scale in (("/sim/motor", 1e-4, "omega_rad_s", 1000.0),
                                        ("/bench/sensor", 1e-2, "torque_nm", 100.0)):
        columns = rec[topic]
        n = columns["t_s"].size
        required = int(np.floor((reached_s - 1.0) / period + 1e-6)) + 1
        assert n >= required, (topic, n, required, reached_s)
        np.testing.assert_allclose(columns["t_s"], np.arange(n) * period, atol=1e-12)
        np.testing.assert_allclose(columns[field], scale * columns["t_s"], rtol=1e-12)


def test_rerun_recovering_reader_gets_the_same_messages(killed: tuple[Path, float]) -> None:
    path, reached_s = killed
    with pytest.raises(ValueError):
        list(McapReader(path).stream())  # without recovery: no summary, unreadable
    rows: dict[str, int] = {}
    last_ns = 0
    for chunk in McapReader(path, recover=True).stream():
        names = chunk.to_record_batch().schema.names
        if any(n.startswith("iwm_bench.") for n in names):
            rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
            if chunk.entity_path == "/sim/motor":
                times = chunk.to_record_batch().column("message_log_time")
                last_ns = max(last_ns, max(t.value for t in times))
    ours = read_recording(path, warn=False)
    assert rows["/sim/motor"] == ours["/sim/motor"]["t_s"].size
    assert rows["/bench/sensor"] == ours["/bench/sensor"]["t_s"].size
    assert (last_ns - 10**18) / 1e9 >= reached_s - 1.0 - 1e-4


MOTOR_CHANNEL = 1  # the first topic written


@pytest.fixture(scope="module")
def complete_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("complete") / "run.mcap"
    run = RunInfo(protocol="step-load", start_time_ns=1_700_000_000_000_000_000)
    with Recorder(path, run=run) as rec:
        for tick in range(200):
            t = tick * 0.01 + np.arange(100) * 1e-4
            rec.write("/sim/motor", t, omega_rad_s=t)
            rec.write("/bench/sensor", tick * 0.01, torque_nm=float(tick))
    return path


def chunk_indexes(path: Path) -> list:
    from mcap.reader import make_reader

    with path.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    return sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)


@pytest.mark.parametrize("chunk_fraction", [1.0, 0.5, 0.2])
def test_truncated_file_is_recovered_with_a_warning(
    complete_file: Path, tmp_path: Path, chunk_fraction: float
) -> None:
    motor = [c for c in chunk_indexes(complete_file) if MOTOR_CHANNEL in c.message_index_offsets]
    target = motor[min(len(motor) - 1, int(len(motor) * chunk_fraction))]
    data = complete_file.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: target.chunk_start_offset + target.chunk_length // 2])  # mid-chunk
    rec = read_recording(cut, warn=False)
    assert rec.recovered and rec.status == "incomplete"
    assert any("no summary" in w for w in rec.warnings)
    full = read_recording(complete_file)["/sim/motor"]["t_s"]
    got = rec["/sim/motor"]["t_s"]
    np.testing.assert_array_equal(got, full[: got.size])  # a prefix, nothing invented
    assert 0 < got.size < full.size


def test_corrupt_chunk_is_skipped_and_named(complete_file: Path, tmp_path: Path) -> None:
    motor = [c for c in chunk_indexes(complete_file) if MOTOR_CHANNEL in c.message_index_offsets]
    target = motor[len(motor) // 2]
    data = bytearray(complete_file.read_bytes())
    start = target.chunk_start_offset + target.chunk_length - target.compressed_size // 2
    data[start : start + 32] = bytes(b ^ 0xFF for b in data[start : start + 32])
    bad = tmp_path / "corrupt.mcap"
    bad.write_bytes(bytes(data))
    rec = read_recording(bad, warn=False)
    assert rec.recovered
    assert any("chunk ending at byte" in w and "skipped" in w for w in rec.warnings), rec.warnings
    full = read_recording(complete_file)["/sim/motor"]["t_s"]
    got = rec["/sim/motor"]["t_s"]
    assert 0 < got.size < full.size
    assert set(got.tolist()) <= set(full.tolist())


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "no such file"),
        (b"", "empty file"),
        (b"t_s,torque_nm\n0,1\n", "not an MCAP file"),
        (b"\x89MCAP0\r\n", "nothing readable"),
    ],
)
def test_bad_input_raises_input_file_error(
    tmp_path: Path, content: bytes | None, message: str
) -> None:
    path = tmp_path / "input.mcap"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(InputFileError, match=message) as info:
        read_recording(path)
    assert info.value.exit_code == ExitCode.BAD_INPUT
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_the_reader_names_every_event_and_channel_it_drops(tmp_path: Path) -> None:
    """Issue 25: nothing the reader leaves out is silent: an undecodable event, a second
    channel of a topic with other fields, a topic that is not numbers each get a warning."""
    from foxglove_schemas_protobuf.Log_pb2 import Log
    from mcap.writer import Writer
    from mcap_protobuf.schema import build_file_descriptor_set

    from bench.recording.schemas import TopicSchema

    path = tmp_path / "mixed.mcap"
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start()
        log_schema = writer.register_schema(Log.DESCRIPTOR.full_name, "protobuf",
                                            build_file_descriptor_set(Log).SerializeToString())
        events = writer.register_channel("/bench/events", "protobuf", log_schema)
        writer.add_message(events, 1, Log(message="kept").SerializeToString(), 1)
        writer.add_message(events, 2, b"\xff\xff\xff\xff", 2)
        for fields, values in ((("a_v",), [0.0, 1.0]), (("b_v",), [0.0, 2.0])):
            schema = TopicSchema("/x", fields)
            sid = writer.register_schema(schema.full_name, "protobuf",
                                         schema.file_descriptor_set())
            channel = writer.register_channel("/x", "protobuf", sid)
            writer.add_message(channel, 3, schema.encode(np.array([values])), 3)
        text = writer.register_schema("Text", "jsonschema", b"{}")
        writer.add_message(writer.register_channel("/text", "json", text), 4, b"{}", 4)
        writer.finish()
    recording = read_recording(path, warn=False)
    assert [e.message for e in recording.events] == ["kept"]
    assert list(recording["/x"]) == ["t_s", "a_v"]
    problems = [w.removeprefix(f"{path}: ") for w in recording.warnings]
    assert problems == [
        "/bench/events: 1 of 2 events not decodable, skipped",
        "/x: 1 messages of channel 3 have other fields (b_v, t_s) than the topic's first "
        "channel, skipped",
        "/text: 1 messages not decodable as numbers, skipped",
    ]
    assert recording.recovered
