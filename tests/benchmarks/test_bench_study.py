"""Benchmarks (``make bench``) of ``bench study`` (issue 14).

- per-point overhead, local cluster, 1 worker: at most 10 % over calling the same point
  functions in a loop in one process (the same tasks, the shared motor run computed once in
  both; both after the imports, with one-thread maths libraries as Dask's workers have);
- 2 workers at least 1.7x faster than 1 on the 2-core reference machine;
- a 1,000-point vibration study (grid, 5 s each): at most 60 s of wall time for the whole
  command, cluster start included;
- issue 28: the whole command (``bench study`` in a fresh process, start-up, report and all) on
  the 160 tasks with 2 workers at least 1.6x faster than with 1, the two alternated in the same
  minutes (medians of 3), and the local cluster's start-up (2 workers, warmed: what the command
  waits for them after reading the study, ``startup_s``) under 1.5 s; each command's seconds
  are printed by where they went, with ``cluster_start_s`` (the start from the command's first
  act) beside.

The loop, the 1-worker and the 2-worker study are measured in 8 interleaved rounds and the best
of each compared: this VM runs in two speeds that switch within seconds (a point takes about
42 ms or about 67 ms, whole rounds at one or the other; seen in the rows' wall times), so a
slow spell must not fall on one side only, and 8 rounds give each side a fast round. Each test
prints every round.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from bench.study import ClusterOptions, run_study
from bench.study.tuning import OWN_WORKER_ENV

MAX_OVERHEAD = 0.10
MIN_SPEEDUP = 1.7
MAX_1000_POINTS_S = 60.0
ROUNDS = 8  # interleaved rounds of loop, 1 worker and 2 workers; the best of each counts

WORK = """
[study]
name = "bench-work"
run = "vibration"
seeds = 4
[study.base]
"protocol.duration_s" = 5.0
[study.axes]
"road.class" = ["A", "B", "C", "D", "E"]
"vehicle.motor_mass_kg" = [10.0, 20.0, 30.0, 40.0]
"protocol.load_torque_nm" = [50.0, 100.0]
"""  # 40 points x 4 seeds = 160 tasks, 2 motor runs

THOUSAND = """
[study]
name = "thousand"
run = "vibration"
seeds = 1
[study.base]
"protocol.duration_s" = 5.0
[study.axes]
"road.class" = ["A", "B", "C", "D", "E"]
"road.speed_m_s" = [10.0, 17.5, 25.0, 32.5, 40.0]
"protocol.load_torque_nm" = [25.0, 56.25, 87.5, 118.75, 150.0]
"vehicle.motor_mass_kg" = [10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0]
"""  # 1,000 points, 5 motor runs

LOOP = """
import json, sys, time
from pathlib import Path
from bench.study.plan import resolve
from bench.study.points import motor_trace, run_point
from bench.study.points import warm_up
from bench.study.spec import load_study

plan = resolve(load_study(Path(sys.argv[1])))
warm_up(plan.tasks[0])
started = time.perf_counter()
traces = {}
for task in plan.tasks:
    if task.motor_key not in traces:
        traces[task.motor_key] = motor_trace(task)
    row = run_point(task, traces[task.motor_key])
    assert row["error"] is None, row["error"]
print(json.dumps({"loop_s": time.perf_counter() - started, "tasks": len(plan.tasks)}))
"""


def _quiet(_text: str) -> None:
    pass


def _loop(study: Path) -> dict:
    # the one-thread maths libraries a Dask worker runs with (its nanny sets them), and the
    # worker's own tuning (bench.study.tuning: malloc thresholds, switch interval); without
    # the MALLOC_TRIM_THRESHOLD_ a nanny leaves in this process's environment once a study has
    # run here (it turns glibc's adaptive mmap threshold off: the loop ran 2-3x slower)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
           "MKL_NUM_THREADS": "1", OWN_WORKER_ENV: "1"}
    env.pop("MALLOC_TRIM_THRESHOLD_", None)
    done = subprocess.run([sys.executable, "-c", LOOP, str(study)], capture_output=True,
                          text=True, timeout=1800, env=env)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("bench-study") / "work.toml"
    path.write_text(WORK)
    return path


def _study(work: Path, out: Path, workers: int) -> dict:
    result = run_study(work, out, ClusterOptions(workers=workers), announce=_quiet,
                       progress=False)
    assert result.complete and result.info["counts"]["failed"] == 0
    return result.info


@pytest.fixture(scope="module")
def rounds(work: Path) -> dict[str, list[float]]:
    """``ROUNDS`` interleaved rounds of the loop, the 1-worker and the 2-worker study (each
    into a fresh ``--out``): the machine's slow spells then fall on all three alike, and the
    best of each is compared."""
    times: dict[str, list[float]] = {"loop": [], "one": [], "two": [], "startup": [],
                                     "tasks": []}
    for i in range(ROUNDS):
        loop = _loop(work)
        times["loop"].append(loop["loop_s"])
        times["tasks"].append(loop["tasks"])
        one = _study(work, work.parent / f"one-{i}", 1)
        times["one"].append(one["compute_s"])
        times["startup"].append(one["startup_s"])
        times["two"].append(_study(work, work.parent / f"two-{i}", 2)["compute_s"])
    return times


def _spread(values: list[float]) -> str:
    return ", ".join(f"{v:.2f}" for v in values)


@pytest.mark.timeout(3600)  # the rounds fixture: 24 studies and loops, minutes on a loaded machine
def test_per_point_overhead_local_one_worker(benchmark, rounds: dict[str, list[float]]) -> None:
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)  # measured in the rounds fixture
    study_s, loop_s = min(rounds["one"]), min(rounds["loop"])
    overhead = study_s / loop_s - 1.0
    benchmark.extra_info.update(study_compute_s=round(study_s, 2), loop_s=round(loop_s, 2),
                                overhead_pct=round(100 * overhead, 1),
                                startup_s=round(min(rounds["startup"]), 2))
    print(f"\nbench study, 1 worker: best {study_s:.2f} s for {rounds['tasks'][0]:.0f} tasks "
          f"(rounds: {_spread(rounds['one'])}; start-up {min(rounds['startup']):.1f} s apart); "
          f"the same point functions in a loop: best {loop_s:.2f} s ({_spread(rounds['loop'])}); "
          f"overhead {100 * overhead:+.1f} % (at most {100 * MAX_OVERHEAD:.0f} %)")
    assert overhead <= MAX_OVERHEAD


@pytest.mark.timeout(3600)  # the rounds fixture, if this test is the first to ask for it
def test_two_workers_speedup(benchmark, rounds: dict[str, list[float]]) -> None:
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)  # measured in the rounds fixture
    one_s, two_s = min(rounds["one"]), min(rounds["two"])
    speedup = one_s / two_s
    benchmark.extra_info.update(one_worker_s=round(one_s, 2), two_workers_s=round(two_s, 2),
                                speedup=round(speedup, 2), cores=os.cpu_count())
    print(f"\nbench study: 1 worker best {one_s:.2f} s ({_spread(rounds['one'])}), 2 workers "
          f"best {two_s:.2f} s ({_spread(rounds['two'])}): {speedup:.2f}x (at least "
          f"{MIN_SPEEDUP}x; {os.cpu_count()} cores, load average now {os.getloadavg()[0]:.1f})")
    assert speedup >= MIN_SPEEDUP


MIN_WHOLE_SPEEDUP = 1.6
MAX_STARTUP_S = 1.5
WHOLE_ROUNDS = 3


def _whole_command(work: Path, out: Path, workers: int) -> tuple[float, dict]:
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "bench", "study", str(work), "--out", str(out),
                           "--workers", str(workers)], capture_output=True, text=True,
                          timeout=1800)
    wall = time.perf_counter() - started
    assert done.returncode == 0, done.stderr
    info = json.loads((out / "study.json").read_text())
    assert info["status"] == "complete" and info["counts"]["failed"] == 0, info
    return wall, info


def _where(wall: float, info: dict) -> str:
    """Where one whole command's seconds went (study.json's figures and the process's wall)."""
    inside = info["startup_s"] + info["compute_s"] + info["report_s"]
    return (f"{wall:5.2f} s = outside run_study {wall - info['wall_s']:.2f} (interpreter, "
            f"CLI imports, exit) + reading/planning {info['wall_s'] - inside:.2f} + waiting "
            f"for workers {info['startup_s']:.2f} (their start {info['cluster_start_s']:.2f} "
            f"from the command's first act) + computing {info['compute_s']:.2f} + results and "
            f"report {info['report_s']:.2f}")


@pytest.mark.timeout(3600)  # six whole studies: minutes each on a loaded machine
def test_whole_command_two_workers_against_one(benchmark, work: Path) -> None:
    """1 worker, 2 workers, alternated ``WHOLE_ROUNDS`` times, each a fresh ``bench study``
    process into a fresh ``--out``: the ratio of the medians, and the 2-worker start-up (what
    the command waited for its warmed workers after reading the study)."""
    walls: dict[int, list[float]] = {1: [], 2: []}
    startups: dict[int, list[float]] = {1: [], 2: []}
    rows: list[str] = []

    def once() -> None:
        for i in range(WHOLE_ROUNDS):
            for workers in (1, 2):
                wall, info = _whole_command(work, work.parent / f"whole-{workers}-{i}", workers)
                walls[workers].append(wall)
                startups[workers].append(info["startup_s"])
                rows.append(f"  round {i + 1}, {workers} worker{'s' if workers > 1 else ' '}: "
                            f"{_where(wall, info)}; load {os.getloadavg()[0]:.1f}")

    load_before = os.getloadavg()[0]
    benchmark.pedantic(once, rounds=1, iterations=1)
    one, two = float(np.median(walls[1])), float(np.median(walls[2]))
    startup = float(np.median(startups[2]))
    speedup = one / two
    benchmark.extra_info.update(one_worker_s=walls[1], two_workers_s=walls[2],
                                startup_one_s=startups[1], startup_two_s=startups[2],
                                speedup=round(speedup, 2))
    line = (f"bench study (160 tasks), the whole command: 1 worker median {one:.2f} s "
            f"({_spread(walls[1])}), 2 workers median {two:.2f} s ({_spread(walls[2])}): "
            f"{speedup:.2f}x (at least {MIN_WHOLE_SPEEDUP}x); local cluster start-up with 2 "
            f"workers {startup:.2f} s ({_spread(startups[2])}; 1 worker "
            f"{_spread(startups[1])}; at most {MAX_STARTUP_S} s); load average "
            f"{load_before:.1f} before, {os.getloadavg()[0]:.1f} after")
    print("\n" + line + "\n" + "\n".join(rows))
    assert speedup >= MIN_WHOLE_SPEEDUP and startup <= MAX_STARTUP_S, line


def test_thousand_point_vibration_study(benchmark, tmp_path: Path) -> None:
    study = tmp_path / "thousand.toml"
    study.write_text(THOUSAND)
    walls: list[float] = []

    def once() -> None:
        started = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "bench", "study", str(study), "--out",
                               str(tmp_path / "out")], capture_output=True, text=True,
                              timeout=3600)
        walls.append(time.perf_counter() - started)
        assert done.returncode == 0, done.stderr

    benchmark.pedantic(once, rounds=1, iterations=1)
    info = json.loads((tmp_path / "out" / "study.json").read_text())
    assert info["counts"]["done"] == 1000 and info["counts"]["failed"] == 0
    benchmark.extra_info.update(wall_s=round(walls[0], 1), startup_s=round(info["startup_s"], 1),
                                compute_s=round(info["compute_s"], 1))
    print(f"\n1,000-point vibration study: {walls[0]:.1f} s wall for the whole command "
          f"(start-up {info['startup_s']:.1f} s, computing {info['compute_s']:.1f} s; at most "
          f"{MAX_1000_POINTS_S:.0f} s; load average now {os.getloadavg()[0]:.1f})")
    assert walls[0] <= MAX_1000_POINTS_S
