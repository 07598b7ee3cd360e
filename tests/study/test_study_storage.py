"""A study whose results cannot grow (its --out on a real tmpfs that fills up mid-study) stops
with exit 4 and one line, its rows so far intact; once there is room again the same command
resumes to completion, no row lost or doubled (issue 29)."""

from __future__ import annotations

import os
import shutil
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from bench.study.plan import resolve
from bench.study.spec import load_study
from tests.study.helpers import write_study

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]


@pytest.fixture
def small_fs(tmp_path: Path) -> Iterator[Path]:
    where = tmp_path / "fs"
    where.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("a small file system needs root and mount(8) (tmpfs); not here")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1024k", "tmpfs", str(where)],
                          capture_output=True, text=True, check=False)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    yield where
    subprocess.run(["umount", "-l", str(where)], check=False)


@pytest.fixture
def cluster() -> Iterator[str]:
    """One local cluster (2 worker processes) for both runs: one start-up, not two."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as c:
        yield c.scheduler_address


def fill_when_first_part(out: Path, fs: Path) -> threading.Thread:
    def watch() -> None:
        deadline = time.monotonic() + 300
        while not list((out / "parts").glob("part-*.parquet")):
            if time.monotonic() > deadline:
                return
            time.sleep(0.002)
        with (fs / "ballast").open("wb", buffering=0) as stream:
            try:
                while True:
                    stream.write(b"\0" * 4096)
            except OSError:
                pass

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


def test_a_study_that_fills_its_disk_stops_and_resumes_to_completion(
    tmp_path: Path, small_fs: Path, cluster: str, run_cli
) -> None:
    study = write_study(tmp_path)  # 16 tasks, in chunks: the disk fills after the first
    out = small_fs / "out"
    filler = fill_when_first_part(out, small_fs)
    stopped = run_cli("study", str(study), "--out", str(out), "--scheduler", cluster)
    filler.join(timeout=10)
    assert stopped.exit_code == 4, stopped.stderr
    errors = [line for line in stopped.stderr.splitlines() if line.startswith("bench: error:")]
    assert len(errors) == 1 and "Traceback" not in stopped.stderr
    assert errors[0].startswith(f"bench: error: {out}: the study's results cannot grow: no "
                                "space left on device; ")
    assert "rows are kept: free some space and run the same command again" in errors[0]
    kept = [pq.read_table(p) for p in sorted((out / "parts").glob("part-*.parquet"))]
    kept_rows = sum(t.num_rows for t in kept)
    assert 0 < kept_rows < 16
    assert f"{kept_rows} of 16 rows are kept" in errors[0]
    assert not list((out / "parts").glob("*.tmp"))  # no partial part left behind

    (small_fs / "ballast").unlink()  # room again
    resumed = run_cli("study", str(study), "--out", str(out), "--scheduler", cluster)
    assert resumed.exit_code == 0, resumed.stderr
    assert f"{kept_rows} already in {out}" in resumed.stderr + resumed.stdout
    table = pq.read_table(out / "results.parquet")
    keys = table["key"].to_pylist()
    assert len(keys) == len(set(keys)) == 16  # none lost, none doubled
    assert set(keys) == {t.key for t in resolve(load_study(study)).tasks}
    assert table["error"].null_count == 16
