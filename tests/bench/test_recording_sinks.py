"""Sink behaviour: a stuck live view never blocks a real-time run; a virtual-clock run waits for
its sinks (bounded backlog); in real time a file writer that falls 2 s behind is a storage fault
(the loop never waits, nothing is dropped); a failing file, or one whose writer does not finish,
aborts the run with the file named."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rerun as rr

from bench.errors import ExitCode, RunAborted
from bench.recording import Recorder, RecordingError, RunInfo, read_recording
from bench.recording import recorder as recorder_module
from bench.recording.blocks import Block
from bench.recording.rerun_sink import RerunSink


class StuckSink(RerunSink):
    """A Rerun sink whose viewer hangs until released; counts what it was given."""

    def __init__(self, max_backlog: int | None) -> None:
        stream = rr.RecordingStream("iwm-bench-test", recording_id="stuck")
        stream.memory_recording()
        super().__init__(stream, max_backlog=max_backlog, send_interval_s=0.0)
        self.release = threading.Event()
        self.samples = 0

    def write_block(self, block: Block) -> None:
        self.release.wait()
        self.samples += block.sample_count


def produce(recorder: Recorder, ticks: int, file_keeps_up: bool = False) -> None:
    """``ticks`` of 100 samples; ``file_keeps_up``: never faster than the file is written (as a
    real-time loop on an idle machine; this one is otherwise far faster than real time)."""
    for tick in range(ticks):
        t = tick * 0.01 + np.arange(100) * 1e-4
        recorder.write("/sim/motor", t, omega_rad_s=t)
        while file_keeps_up and recorder.mcap is not None and recorder.mcap.backlog:
            time.sleep(0.001)


def test_realtime_run_never_waits_for_a_stuck_view(tmp_path: Path) -> None:
    sink = StuckSink(max_backlog=None)
    recorder = Recorder(tmp_path / "rt.mcap", run=RunInfo(protocol="x", clock="realtime"),
                        rerun=sink)
    produce(recorder, 500, file_keeps_up=True)  # 5 s of bench time, 20 flushes, view stuck
    assert recorder.bench_time_s == pytest.approx(4.9999)
    sink.release.set()
    recorder.finish("success")
    assert sink.samples == 50_000  # the backlog was merged and sent, nothing dropped
    assert recorder.storage_fault is None  # the live view is best-effort: never a fault
    assert read_recording(tmp_path / "rt.mcap")["/sim/motor"]["t_s"].size == 50_000


def test_virtual_clock_run_waits_for_its_sinks(tmp_path: Path) -> None:
    sink = StuckSink(max_backlog=2)
    recorder = Recorder(tmp_path / "v.mcap", run=RunInfo(protocol="x", clock="virtual"),
                        rerun=sink)
    producer = threading.Thread(target=produce, args=(recorder, 500), daemon=True)
    producer.start()
    producer.join(timeout=2.0)
    assert producer.is_alive(), "a virtual-clock run must be paced by its slowest sink"
    assert recorder.bench_time_s < 1.5  # at most a few flush intervals ahead of the stuck sink
    sink.release.set()
    producer.join(timeout=30.0)
    assert not producer.is_alive()
    recorder.finish("success")
    assert sink.samples == 50_000


def test_a_failing_file_aborts_the_run_naming_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "disk.mcap"
    recorder = Recorder(path, run=RunInfo(protocol="x", clock="virtual"))
    assert recorder.mcap is not None

    def disk_full(*args: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(recorder.mcap._writer, "write_fixed_chunk", disk_full)
    with pytest.raises(RunAborted, match="recording failed: no space left on device") as info:
        produce(recorder, 200)
        recorder.flush()
        recorder.finish("success")
    assert str(path) in str(info.value) and info.value.exit_code == ExitCode.ABORTED


def test_an_uncreatable_file_is_exit_3(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="cannot create recording") as info:
        Recorder(tmp_path / "missing-dir" / "run.mcap", run=RunInfo(protocol="x"))
    assert info.value.exit_code == ExitCode.BAD_INPUT


def test_realtime_file_writer_2_s_behind_is_a_storage_fault_and_nothing_is_dropped(
    tmp_path: Path
) -> None:
    """A file writer that falls behind in real time: up to 2 s of blocks wait for it (8 of
    0.25 s), the loop is never held up, then the recorder reports the slow disk (the runner
    trips on it); the blocks with no room wait in memory and reach the file at the end."""
    path = tmp_path / "rt.mcap"
    recorder = Recorder(path, run=RunInfo(protocol="x", clock="realtime"))
    recorder.raise_on_storage_fault = False  # as the bench runner does
    assert recorder.mcap is not None and recorder.file_queue_blocks == 8
    release = threading.Event()
    write_block = recorder.mcap.write_block
    backlog: list[int] = []
    faults: list[str | None] = []

    def stuck_write(block: Block) -> None:
        release.wait()
        write_block(block)

    recorder.mcap.write_block = stuck_write  # type: ignore[method-assign]
    started = time.perf_counter()
    for tick in range(500):  # 5 s of bench time, 20 flushes, while the file is stuck
        t = tick * 0.01 + np.arange(100) * 1e-4
        recorder.write("/sim/motor", t, omega_rad_s=t)
        if tick == 250:
            recorder.event(2.5, "info", "mark while stuck")
        backlog.append(recorder.mcap.backlog)
        faults.append(recorder.storage_fault)
    produced_s = time.perf_counter() - started
    assert max(backlog) <= recorder.file_queue_blocks
    assert produced_s < 1.0, f"the loop was held up {produced_s:.2f} s by a stuck file"
    first = next(i for i, f in enumerate(faults) if f is not None)
    assert 200 <= first <= 250  # 2 s (+ the block being written, + the unsealed one)
    assert faults[-1] == (f"the disk holding {tmp_path} is too slow: 2 s of recording wait to "
                          "be written")
    release.set()
    recorder.finish("abort", f"recording: {faults[-1]}")
    recording = read_recording(path)
    np.testing.assert_allclose(recording["/sim/motor"]["t_s"],  # every sample, in order
                               np.arange(50_000) * 1e-4, atol=1e-9)
    messages = [e.message for e in recording.events]
    assert "mark while stuck" in messages
    assert messages[-1] == f"run ended: abort (recording: {faults[-1]})"


def test_a_file_writer_that_does_not_finish_is_an_abort_naming_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Issue 25: a recording sink stuck at the end is never a success with a truncated file."""
    monkeypatch.setattr(recorder_module, "CLOSE_TIMEOUT_S", 0.5)
    path = tmp_path / "stuck.mcap"
    recorder = Recorder(path, run=RunInfo(protocol="x", clock="virtual"))
    assert recorder.mcap is not None
    release = threading.Event()
    write_end = recorder.mcap.write_end

    def stuck_end(status: str, reason: str, end_t_s: float) -> None:
        release.wait()
        write_end(status, reason, end_t_s)

    recorder.mcap.write_end = stuck_end  # type: ignore[method-assign]
    produce(recorder, 50)
    try:
        with pytest.raises(RunAborted, match=r"did not finish within 0\.5 s") as info:
            recorder.finish("success")
        assert str(path) in str(info.value) and "may be incomplete" in str(info.value)
    finally:
        release.set()
