"""Ctrl-C on `bench study` (a real process, SIGINT to its process group as a terminal sends it):
every finished point is kept, and running again resumes to the results of an uninterrupted
study."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from tests.study.helpers import reproducible, write_study

BENCH = Path(sys.executable).with_name("bench")
TASKS = 160  # 8 points x 20 seeds of 1 s, about 3 s of work on 2 workers here


def _start(study: Path, out: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen([str(BENCH), "study", str(study), "--out", str(out), "--workers",
                             "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)


def _start_until_the_first_part(tmp_path: Path) -> tuple[Path, Path, subprocess.Popen[bytes]]:
    """A 160-point study started on 2 workers, once its first part file is on disk. The first
    row is written at once (then every flush), and a signal follows within the polling's 10 ms:
    the seconds of work left make it land mid-study."""
    study = write_study(tmp_path, duration=1.0)
    study.write_text(study.read_text().replace("seeds = 2", "seeds = 20"))
    out = tmp_path / "out"
    proc = _start(study, out)
    deadline = time.monotonic() + 300
    while not list((out / "parts").glob("part-*.parquet")):
        if proc.poll() is not None or time.monotonic() > deadline:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
            raise AssertionError(f"no part file: {proc.communicate()}")
        time.sleep(0.01)
    return study, out, proc


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_sigint_keeps_finished_points_and_resumes_to_the_same_results(tmp_path: Path) -> None:
    study, out, proc = _start_until_the_first_part(tmp_path)
    try:
        os.killpg(proc.pid, signal.SIGINT)
        _, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    text = stderr.decode()
    assert proc.returncode == 4, text
    assert "interrupted" in text and "run the same command again to resume" in text
    assert "Traceback" not in text  # the workers ignore the terminal's SIGINT
    kept = pq.read_table(out / "results.parquet")
    assert 0 < kept.num_rows < TASKS
    assert kept["error"].null_count == kept.num_rows  # interrupted points are not failures
    resumed = subprocess.run([str(BENCH), "study", str(study), "--out", str(out), "--json"],
                             capture_output=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr.decode()
    assert f"{kept.num_rows} already in" in resumed.stderr.decode()
    fresh = subprocess.run([str(BENCH), "study", str(study), "--out", str(tmp_path / "fresh")],
                           capture_output=True, timeout=600)
    assert fresh.returncode == 0, fresh.stderr.decode()
    assert reproducible(out).num_rows == TASKS
    assert reproducible(out).equals(reproducible(tmp_path / "fresh"))


def _descendants(pid: int) -> set[int]:
    """Every process below ``pid`` now (by the parent ids in /proc)."""
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:  # gone meanwhile
                continue
            parents[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    found: set[int] = set()
    frontier = {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie has exited (reparented; its reaper may be slow)


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_no_worker_or_fork_server_outlives_a_killed_command(tmp_path: Path) -> None:
    """SIGKILL of the command alone (no handler runs): its fork server and its two workers
    end by themselves, none left computing."""
    _, _, proc = _start_until_the_first_part(tmp_path)
    children: set[int] = set()
    try:
        children = _descendants(proc.pid)
        assert len(children) >= 3, children  # the fork server and two workers at least
        proc.kill()
        proc.wait(timeout=30)
        deadline = time.monotonic() + 60
        while any(_alive(p) for p in children) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [p for p in children if _alive(p)]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        for pid in children:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
