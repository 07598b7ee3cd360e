"""``bench run --realtime`` on the simulated bench serves it from a child process (``bench sim
serve``) and never leaves that child behind: a Ctrl-C at the terminal, SIGTERM, a SIGKILL of the
run, a crash of the child. Real processes throughout; the child found by its parent's pid in
/proc and checked gone by its own pid."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bench.backends.served import private_group
from bench.clocks import REALTIME_NICE
from bench.recording import read_recording

pytestmark = pytest.mark.timeout(240)
REPO = Path(__file__).resolve().parents[2]
# signals and crashes, not a busy shared machine's host stalls (as tests/bench/test_run_signals)
ARGS = ("run", "step-load", "--realtime", "--set", "limits.watchdog_ticks=50",
        "--set", "can.heartbeat_timeout_s=2.0", "--set", "limits.max_lateness_s=2.0",
        "--set", "limits.disagreement_s=1.0")
START_TIMEOUT_S = 120.0
GONE_TIMEOUT_S = 30.0


def _state(pid: int) -> str | None:
    """The process's state letter from /proc (None: no such process)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    return stat.rpartition(")")[2].split()[0]


def _alive(pid: int) -> bool:
    return _state(pid) not in (None, "Z", "X")  # a zombie has ended (its reaper is not ours)


def _served_child(parent: int) -> int | None:
    """The pid of ``parent``'s ``bench sim serve`` child, if it has one now."""
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if int(stat.rpartition(")")[2].split()[1]) == parent and b"serve" in cmdline and \
                b"sim" in cmdline:
            return int(entry.name)
    return None


def _start(tmp_path: Path) -> tuple[subprocess.Popen[bytes], Path, Path]:
    """A ``bench run`` in a session of its own (as a terminal's foreground job)."""
    out, err = tmp_path / "run", tmp_path / "stderr.txt"
    with err.open("wb") as stderr:
        process = subprocess.Popen([sys.executable, "-m", "bench", *ARGS, "--out", str(out)],
                                   cwd=REPO, stdout=subprocess.DEVNULL, stderr=stderr,
                                   start_new_session=True, env={**os.environ, "COLUMNS": "200"})
    return process, out, err


def _running_child(process: subprocess.Popen[bytes], out: Path, err: Path,
                   bench_s: float = 1.0) -> int:
    """The served child's pid, once the run's recording holds ``bench_s`` of the run."""
    deadline = time.monotonic() + START_TIMEOUT_S
    child = None
    while time.monotonic() < deadline and process.poll() is None:
        child = child or _served_child(process.pid)
        mcap = out / "run.mcap"
        if child is not None and mcap.exists() and mcap.stat().st_size:
            try:
                loop = read_recording(mcap, warn=False)["/bench/loop"]
                if loop["t_s"].size and loop["t_s"][-1] >= bench_s:
                    return child
            except Exception:  # mid-write, or the topic not yet there: again
                pass
        time.sleep(0.05)
    process.kill()
    raise AssertionError(f"run did not reach {bench_s} s with a served child ({child}): "
                         f"{process.wait()} {err.read_text()}")


def _assert_gone(pid: int) -> None:
    deadline = time.monotonic() + GONE_TIMEOUT_S
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(pid), f"the served child {pid} outlived its run ({_state(pid)})"


@pytest.mark.parametrize("how", ["ctrl-c", "sigterm"])
def test_a_stopped_run_stops_its_served_child_after_the_safe_sequence(tmp_path: Path,
                                                                      how: str) -> None:
    process, out, err = _start(tmp_path)
    child = _running_child(process, out, err)
    assert _alive(child)
    if os.geteuid() == 0:  # it may raise its priority here: the child runs at the run's
        assert os.getpriority(os.PRIO_PROCESS, child) == REALTIME_NICE
    if how == "ctrl-c":  # the terminal's SIGINT goes to the whole foreground process group
        os.killpg(process.pid, signal.SIGINT)
    else:
        process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=60) == 4, err.read_text()
    _assert_gone(child)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trip"]["cause"] == "estop", summary
    # the child was not in the terminal's group: it served until the load was off
    assert all(step["confirmed"] for step in summary["safe_sequence"]), summary
    recording = read_recording(out / "run.mcap")
    assert recording.metadata["run"]["served_by"] == f"bench sim serve (pid {child})"
    # the run took its real-time priority before it started the child, which inherited it
    priority = [e.message for e in recording.events if e.message.startswith("real time at")]
    assert len(priority) == 1, priority
    if os.geteuid() == 0:
        assert priority[0] == f"real time at nice {REALTIME_NICE} (raised from " \
            f"{os.getpriority(os.PRIO_PROCESS, 0)})", priority


def test_a_killed_run_leaves_no_served_child(tmp_path: Path) -> None:
    process, out, err = _start(tmp_path)
    child = _running_child(process, out, err)
    process.kill()  # no handler, no finally: the kernel tells the child (PR_SET_PDEATHSIG)
    process.wait(timeout=30)
    _assert_gone(child)


def test_a_crashed_served_child_aborts_the_run(tmp_path: Path) -> None:
    process, out, err = _start(tmp_path)
    child = _running_child(process, out, err)
    os.kill(child, signal.SIGKILL)
    assert process.wait(timeout=120) == 4, err.read_text()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "abort", summary
    assert f"the served simulated bench (pid {child}) stopped (signal SIGKILL)" in \
        summary["reason"], summary["reason"]
    assert not all(step["confirmed"] for step in summary["safe_sequence"])  # nobody to confirm


def test_every_run_has_a_group_of_its_own() -> None:
    groups = {private_group() for _ in range(50)}
    assert len(groups) == 50
    assert all(g.startswith("239.") and 64 <= int(g.split(".")[1]) < 128 for g in groups)
