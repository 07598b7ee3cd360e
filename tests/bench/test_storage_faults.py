"""Storage faults stop a run safely and lose nothing recorded (issue 29): a file system that
fills up mid-run (a real tmpfs, filled by a ballast file once the recording reaches 1 MB), the
run directory removed mid-run, a file writer that stalls for 3 s in real time, a pre-flight
refusal when the output's file system is too small, ``summary.json`` written atomically.

Each run ends with exit 4 and one line on stderr, the safe sequence in order (release the
load, then disable the drive) in the summary and in the recording, and the recording readable
up to the fault by ours and by the independent ``mcap`` reader.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from bench.recording import read_recording
from bench.recording.durable_file import DurableFile
from bench.session.files import write_summary

SHORT = ("--set", "protocol.duration_s=2.5")  # the load step at 1.5 s, then 1 s loaded
ONE_MB = 1_000_000
# real time on a shared machine: the watchdog, the drive's heartbeat and the lateness limit made
# lenient (as the other real-time tests do), so that only the storage fault under test stops the
# run (served by a child process, a run at load 5-8 on 2 cores saw ticks 0.10-0.12 s late)
LENIENT = ("--set", "limits.watchdog_ticks=50", "--set", "can.heartbeat_timeout_s=2.0",
           "--set", "limits.max_lateness_s=2.0")


@pytest.fixture
def small_fs(tmp_path: Path) -> Iterator[Callable[[int], Path]]:
    """``small_fs(kib)``: a tmpfs of that size, mounted below tmp_path, unmounted at the end."""
    mounted: list[Path] = []

    def mount(kib: int) -> Path:
        where = tmp_path / f"fs{len(mounted)}"
        where.mkdir()
        if os.geteuid() != 0 or shutil.which("mount") is None:
            pytest.skip("a small file system needs root and mount(8) (tmpfs); not here")
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={kib}k", "tmpfs",
                               str(where)], capture_output=True, text=True, check=False)
        if done.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
        mounted.append(where)
        return where

    yield mount
    for where in mounted:
        subprocess.run(["umount", "-l", str(where)], check=False)


def when_recording_reaches(path: Path, size: int, action: Callable[[], None]) -> threading.Thread:
    """Run ``action`` on a thread once ``path`` holds ``size`` bytes (what happens to a disk
    while the bench writes: another process fills it, someone removes the directory)."""

    def watch() -> None:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            with_size = path.stat().st_size if path.exists() else 0
            if with_size >= size:
                action()
                return
            time.sleep(0.002)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


def fill(directory: Path) -> Callable[[], None]:
    def ballast() -> None:
        with (directory / "ballast").open("wb", buffering=0) as stream:
            chunk = b"\0" * 4096
            try:
                while True:
                    stream.write(chunk)
            except OSError:
                pass  # full

    return ballast


def assert_stopped_safely(result, run_dir: Path, reason: str,  # type: ignore[no-untyped-def]
                          schedule_ticks: int = 250) -> dict:
    """Exit 4, one line, the safe sequence in order, the recording readable up to the fault."""
    assert result.exit_code == 4, result.stderr
    assert result.stderr.splitlines() == [f"bench: error: run aborted: {reason}"], result.stderr
    summary = json.loads(result.stdout)
    assert summary["status"] == "abort" and summary["reason"] == reason
    assert summary["trip"] == {"cause": "recording", "message": reason}
    assert [s["name"] for s in summary["safe_sequence"]] == ["release load", "disable drive"]
    assert all(s["confirmed"] for s in summary["safe_sequence"])
    assert 0 < summary["ticks"] < schedule_ticks  # stopped at the fault, not at the end

    recording = read_recording(run_dir / "run.mcap")
    assert recording.status == "abort" and recording.reason == reason
    assert not recording.recovered  # the end fitted: status, summary, footer
    messages = [e.message for e in recording.events]
    order = [f"supervisor: {reason}", "safe sequence: release load",
             "safe sequence: release load: done", "safe sequence: disable drive",
             "safe sequence: disable drive: done", f"run ended: abort ({reason})"]
    found = [next(i for i, m in enumerate(messages) if m.startswith(o)) for o in order]
    assert found == sorted(found), messages
    # the file holds every tick from the start on, one /bench/loop row each, no gap (the
    # closing message after the safe sequence, `closing` 1, is not a tick's)
    loop = recording["/bench/loop"]
    kept = loop["tick"][loop["closing"] == 0]
    ticks = summary["ticks"]
    assert 50 <= kept.size <= ticks  # the fault came after 1 MB (~0.7 s)
    np.testing.assert_array_equal(kept, np.arange(kept.size))
    lost = [m for m in messages if m.startswith("recorder: the samples from t = ")]
    if kept.size < ticks:  # what did not fit is said, never silently missing
        assert len(lost) == 1 and lost[0].endswith(
            f"s on are not (all) in the file: {reason.removeprefix('recording: ')}"), lost
        lost_from = float(lost[0].split("t = ")[1].split(" s")[0])
        # from the end of the last whole block: a block cut short may have some topics in
        assert kept.size / 100 - 0.26 <= lost_from <= kept.size / 100 + 0.025
    sensor_t = recording["/bench/sensor"]["t_s"]
    with (run_dir / "run.mcap").open("rb") as stream:  # the independent reader agrees
        reader = make_reader(stream)
        counted = reader.get_summary().statistics.channel_message_counts  # type: ignore[union-attr]
        topics = {c.id: c.topic for c in reader.get_summary().channels.values()}  # type: ignore[union-attr]
        by_topic = {topics[k]: v for k, v in counted.items()}
        stream.seek(0)
        n = sum(1 for _ in make_reader(stream).iter_messages(topics=["/bench/sensor"]))
    assert n == by_topic["/bench/sensor"] == sensor_t.size
    return summary


def test_a_disk_that_fills_up_mid_run_trips_it_virtual_clock(small_fs, run_cli) -> None:
    fs = small_fs(10 << 10)  # 10 MiB: twice the estimate fits
    out = fs / "run"
    when_recording_reaches(out / "run.mcap", ONE_MB, fill(fs))
    result = run_cli("run", "step-load", "--out", str(out), "--json", *SHORT)
    assert_stopped_safely(result, out, "recording: no space left on device")


def test_a_disk_that_fills_up_mid_run_trips_it_in_real_time(small_fs, run_cli) -> None:
    fs = small_fs(10 << 10)  # 10 MiB: twice the estimate fits
    out = fs / "run"
    # in real time the world is served by a child process: no ground truth in the recording,
    # about 120 kB per second of run, so the disk fills once it holds 100 kB (about 1 s in)
    when_recording_reaches(out / "run.mcap", ONE_MB // 10, fill(fs))
    result = run_cli("run", "step-load", "--out", str(out), "--json", "--realtime", *SHORT,
                     *LENIENT)
    assert_stopped_safely(result, out, "recording: no space left on device")


def test_the_run_directory_removed_mid_run_trips_it_and_the_recording_is_put_back(
    tmp_path: Path, run_cli
) -> None:
    parent = tmp_path / "campaign"
    out = parent / "run"
    when_recording_reaches(out / "run.mcap", ONE_MB, lambda: shutil.rmtree(parent))
    result = run_cli("run", "step-load", "--out", str(out), "--json", *SHORT)
    assert_stopped_safely(result, out, "recording: the run directory is gone")
    assert json.loads((out / "summary.json").read_text())["status"] == "abort"


def test_a_writer_stalling_3_s_never_stalls_the_tick_and_trips_the_run_naming_the_disk(
    tmp_path: Path, run_cli, monkeypatch: pytest.MonkeyPatch
) -> None:
    write = DurableFile.write
    stalled: list[float] = []

    def slow_write(self: DurableFile, data: bytes) -> int:  # a disk that stops for 3 s once
        if not stalled and self.tell() > 50_000:
            stalled.append(time.monotonic())
            time.sleep(3.0)
        return write(self, data)

    monkeypatch.setattr(DurableFile, "write", slow_write)
    out = tmp_path / "run"
    result = run_cli("run", "step-load", "--out", str(out), "--json", "--realtime",
                     "--set", "protocol.duration_s=3", *LENIENT)
    reason = (f"recording: the disk holding {out} is too slow: 2 s of recording wait to be "
              "written")
    summary = assert_stopped_safely(result, out, reason, schedule_ticks=300)
    loop = read_recording(out / "run.mcap")["/bench/loop"]
    loop = {name: values[loop["closing"] == 0] for name, values in loop.items()}  # ticks' rows
    # every tick is in the file (nothing dropped: the queue's blocks waited in memory) and
    # none was held up by the stalled writer: 2 s of ticks from the stall to the trip
    ticks = summary["ticks"]
    np.testing.assert_array_equal(loop["tick"], np.arange(ticks))
    assert ticks > 200
    # A tick that waited for the writer would make the next one late by up to the stall (3 s)
    # at once. A machine short of CPU makes ticks late too, but a few ms more each tick (the run
    # and its served child take about 0.55 of a core: given 0.6, ticks ended up 0.1-0.5 s late)
    # or by a host pause of ~0.1-0.25 s: so the test is the step from one tick to the next.
    late = loop["lateness_s"]
    step = np.diff(late, prepend=0.0)
    worst = int(step.argmax())
    assert step[worst] < 0.5, f"tick {worst} came {step[worst]:.3f} s later than the one before"


def test_preflight_refuses_a_file_system_too_small_for_the_recording(small_fs, run_cli) -> None:
    fs = small_fs(1024)
    out = fs / "run"
    result = run_cli("run", "step-load", "--out", str(out))
    assert result.exit_code == 3
    line = result.stderr.strip()
    assert "\n" not in line
    assert line.startswith(f"bench: error: --out {out}: 1.0 MiB free on the file system of {fs}")
    assert "less than twice the recording this run writes (about 7.9 MiB)" in line
    assert not out.exists()


def test_summary_is_written_atomically_and_says_why_it_could_not_be(small_fs) -> None:
    fs = small_fs(256)
    path = fs / "summary.json"
    assert write_summary(path, {"status": "success"}) is None
    fill(fs)()
    assert write_summary(path, {"status": "abort", "big": "x" * 300_000}) == \
        "no space left on device"
    assert json.loads(path.read_text()) == {"status": "success"}  # the old one, whole
    assert sorted(p.name for p in fs.iterdir()) == ["ballast", "summary.json"]  # no leftover
    gone = fs / "gone" / "summary.json"
    assert write_summary(gone, {}) == "the run directory is gone"


@pytest.mark.parametrize("as_json", [True, False], ids=["json", "table"])
def test_an_unwritable_summary_is_shown_and_the_exit_stays_honest_and_the_estimate_holds(
    small_fs, run_cli, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, as_json: bool
) -> None:
    """summary.json on a file system that is full (a real one: the run itself records to
    tmp_path): the summary is on stdout with --json, else on stderr after the table; one
    warning (or error) line saying so; the exit code the run's own. The same run's recording
    checks the pre-flight's size estimate: never below, at most 30 % above."""
    import bench.session.bench_run as bench_run
    from bench.config import DEFAULT_BENCH_CONFIG
    from bench.session.storage import estimate_recording_bytes

    full = small_fs(64)
    fill(full)()
    monkeypatch.setattr(bench_run, "write_summary",
                        lambda path, summary: write_summary(full / path.name, summary))
    out = tmp_path / "run"
    result = run_cli("run", "step-load", "--out", str(out), *(["--json"] if as_json else []),
                     *SHORT)
    lines = result.stderr.splitlines()
    if as_json:
        summary, last = json.loads(result.stdout), lines
        where = "stdout"
    else:
        summary, last = json.loads("\n".join(lines[:-1])), lines[-1:]
        where = "stderr"
        assert "summary:   NOT WRITTEN (on stderr)" in result.stdout
    assert result.exit_code == {"success": 0, "fail": 1}[summary["status"]], result.stderr
    expected = f"summary.json not written (no space left on device): the summary is on {where}"
    if summary["status"] == "success":
        assert last == [f"bench: warning: {expected}"]
    else:
        assert last == [f"bench: error: {summary['reason']}; {expected}"]
    assert summary["ticks"] == 250 and summary["recording"] == str(out / "run.mcap")
    assert not (out / "summary.json").exists() and not (full / "summary.json").exists()

    if as_json:
        loaded, protocol = bench_run.prepare("step-load", DEFAULT_BENCH_CONFIG, SHORT[1:])
        estimate = estimate_recording_bytes(loaded.config, protocol.schedule, "test")
        actual = (out / "run.mcap").stat().st_size
        assert actual <= estimate <= 1.3 * actual, (actual, estimate)


def test_replay_onto_a_full_disk_is_one_line_and_exit_4(small_fs, run_cli,
                                                         tmp_path: Path) -> None:
    from bench.recording import Recorder, RunInfo

    source = tmp_path / "run.mcap"
    t = np.arange(1, 20_001) / 1e4
    te = np.where(t >= 1.0, 100.0, 2.0) * (1 + 0.05 * np.sin(2 * np.pi * 381.97 * t))
    with Recorder(source, run=RunInfo(protocol="step-load")) as rec:
        rec.write("/sim/motor", t, te_nm=te, omega_rad_s=np.full_like(t, 100.0))
    fs = small_fs(128)
    result = run_cli("replay", str(source), "--torque", "truth", "--out", str(fs / "rp"))
    assert result.exit_code == 4
    assert result.stderr.splitlines() == [
        f"bench: error: {fs / 'rp'}: replay not written: no space left on device"]


def test_a_run_whose_file_writer_does_not_finish_is_an_abort_naming_it(
    tmp_path: Path, run_cli, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Issue 25: the recording's writer stuck at the end is never a success (the file may be
    truncated): the run is an abort naming it, exit 4, one line."""
    from bench.recording import recorder as recorder_module
    from bench.recording.mcap_sink import McapSink

    monkeypatch.setattr(recorder_module, "CLOSE_TIMEOUT_S", 0.5)
    release = threading.Event()
    write_end = McapSink.write_end

    def stuck_end(self: McapSink, status: str, reason: str, end_t_s: float) -> None:
        release.wait(30)
        write_end(self, status, reason, end_t_s)

    monkeypatch.setattr(McapSink, "write_end", stuck_end)
    out = tmp_path / "run"
    try:
        result = run_cli("run", "step-load", "--out", str(out), "--json", *SHORT)
    finally:
        release.set()
    reason = (f"recording: the file writer did not finish within 0.5 s: {out / 'run.mcap'} "
              "may be incomplete")
    assert result.exit_code == 4, result.stderr
    assert result.stderr.splitlines() == [f"bench: error: run aborted: {reason}"]
    summary = json.loads(result.stdout)
    assert summary["status"] == "abort" and summary["reason"] == reason
    assert summary["ticks"] == 250  # the run itself completed
    assert summary["trip"] == {"cause": "recording", "message": reason}


@pytest.mark.parametrize("reserve", [True, False], ids=["fallocate", "no-fallocate"])
def test_a_full_disk_leaves_a_clean_prefix_with_or_without_a_reserve(
    small_fs, monkeypatch: pytest.MonkeyPatch, reserve: bool
) -> None:
    """The recorder alone on a 384 KiB tmpfs: with the reserve (Linux fallocate) the fault is
    seen while the end still fits, so the file is complete; without it (another OS or file
    system) the failed write is cut back to the last complete chunk: no torn record, every
    sample before the fault readable, by ours and by the mcap reader."""
    from mcap.stream_reader import StreamReader

    from bench.recording import Recorder, RunInfo, durable_file

    if not reserve:
        monkeypatch.setattr(durable_file, "_FALLOCATE", None)
    fs = small_fs(384)
    path = fs / "run.mcap"
    recorder = Recorder(path, run=RunInfo(protocol="x", clock="virtual"))
    recorder.raise_on_storage_fault = False
    rng = np.random.default_rng(7)  # incompressible samples: the disk fills in ~1 s
    tick = 0
    while recorder.storage_fault is None and tick < 5000:
        t = tick * 0.01 + np.arange(100) * 1e-4
        recorder.write("/sim/motor", t, omega_rad_s=rng.normal(size=100))
        recorder.write("/bench/loop", tick * 0.01, tick=float(tick))
        tick += 1
    assert recorder.storage_fault == "no space left on device"
    recorder.event(tick * 0.01, "error", "supervisor: recording: no space left on device")
    recorder.finish("abort", "recording: no space left on device")
    recording = read_recording(path, warn=False)
    kept = recording["/bench/loop"]["tick"]
    np.testing.assert_array_equal(kept, np.arange(kept.size))
    assert kept.size > 20
    assert not [w for w in recording.warnings if "stopped at byte" in w]  # no torn record
    with path.open("rb") as stream:  # the independent reader, front to back
        records = list(StreamReader(stream).records)
    assert records
    if reserve:
        assert recording.status == "abort" and not recording.recovered
        assert "supervisor: recording: no space left on device" in \
            [e.message for e in recording.events]
    else:
        assert recording.status in ("abort", "incomplete"), recording.status


def test_a_file_size_limit_mid_run_trips_it_any_user(tmp_path: Path) -> None:
    """The same fault without root or tmpfs: ``bench run`` in a process whose RLIMIT_FSIZE
    stops the recording at 1.5 MB (the kernel's EFBIG, "File too large"): exit 4, one line,
    the safe sequence in order, the recording readable up to the fault."""
    import resource
    import sys

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (1_500_000, 1_500_000))

    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "bench", "run", "step-load", "--out", str(out),
                           "--json", *SHORT], preexec_fn=limit, capture_output=True, text=True,
                          timeout=120, check=False, cwd=tmp_path)

    class Result:
        exit_code, stdout, stderr = done.returncode, done.stdout, done.stderr

    assert_stopped_safely(Result, out, "recording: file too large")
