"""Benchmarks (``make bench``) of ``bench run step-load``, the whole command in a fresh process.

Requirements (issues 7, 12 and 28):
- virtual clock, the 5 s protocol, drivers over the emulator's pty and a python-can bus,
  recording on: at most 5 s wall for the whole command, start-up included;
- the same whole command at most 1.3x ``bench sim step-load`` (the pure model through the same
  CLI and recorder), the two run alternately in the same minutes, medians compared;
- real time at 100 Hz, the simulated bench served by a child process (``bench sim serve``, as a
  real bench's instruments are other processes): in three runs out of three, tick lateness p99
  within 1 ms of a bare Python deadline loop measured around each run (the machine's own
  floor) and each of the first ten ticks within 5 ms; the benchmark fails (it does not xfail);
- the hardware backend against ``bench sim serve`` in another process (``test_bench_hardware``).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from bench.recording import read_recording
from tests.benchmarks.floor import bare_deadline_loop_lateness, lateness_figures

REQUIRED_WALL_S = 5.0
REQUIRED_OVER_FLOOR_S = 0.001  # bench lateness p99 at most the bare loop's p99 + 1 ms


def _bench_run(out: Path, *args: str) -> tuple[float, dict]:
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "bench", "run", "step-load", "--out", str(out), *args],
        capture_output=True, text=True, timeout=120,
    )
    wall = time.perf_counter() - start
    assert done.returncode == 0, done.stderr
    return wall, json.loads((out / "summary.json").read_text())


def test_virtual_step_load_whole_command(benchmark, tmp_path: Path) -> None:
    _bench_run(tmp_path / "warm-up")  # the numba cache and the OS file cache, as after install
    runs = iter(range(100))

    def once() -> float:
        wall, summary = _bench_run(tmp_path / f"run-{next(runs)}")
        assert summary["passed"]
        return wall

    benchmark.pedantic(once, rounds=3, iterations=1)
    benchmark.extra_info["required_max_s"] = REQUIRED_WALL_S
    assert benchmark.stats["max"] <= REQUIRED_WALL_S


REQUIRED_OVER_MODEL = 1.3  # bench run step-load / bench sim step-load, medians, alternated
ALTERNATIONS = 5


def _sim_step_load(out: Path) -> float:
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "bench", "sim", "step-load", "--json",
                           "--out", str(out)], capture_output=True, text=True, timeout=120)
    wall = time.perf_counter() - start
    assert done.returncode == 0, done.stderr
    return wall


def test_virtual_step_load_against_the_pure_model(benchmark, tmp_path: Path) -> None:
    """A B A B: the whole ``bench run step-load`` and ``bench sim step-load``, each in a fresh
    process, alternated so that both see the same machine; the ratio of their medians."""
    _bench_run(tmp_path / "warm-up", "--json")
    _sim_step_load(tmp_path / "warm-up-model")
    runs: list[float] = []
    models: list[float] = []

    def once() -> None:
        for i in range(ALTERNATIONS):
            wall, summary = _bench_run(tmp_path / f"run-{i}", "--json")
            assert summary["passed"], summary["reason"]
            runs.append(wall)
            models.append(_sim_step_load(tmp_path / f"model-{i}"))

    benchmark.pedantic(once, rounds=1, iterations=1)
    run_s, model_s = float(np.median(runs)), float(np.median(models))
    ratio = run_s / model_s
    benchmark.extra_info.update({"run_median_s": run_s, "model_median_s": model_s,
                                 "over_model_s": run_s - model_s,
                                 "ratio": ratio, "required_max_ratio": REQUIRED_OVER_MODEL})
    line = (f"bench run step-load {run_s:.2f} s (median of {len(runs)}: "
            f"{', '.join(f'{w:.2f}' for w in runs)}); bench sim step-load alternated "
            f"{model_s:.2f} s ({', '.join(f'{w:.2f}' for w in models)}): {ratio:.2f}x, "
            f"allowed {REQUIRED_OVER_MODEL:g}x; the run's own cost over the model's "
            f"{run_s - model_s:.2f} s, allowed {(REQUIRED_OVER_MODEL - 1) * model_s:.2f} s")
    print(line)
    assert ratio <= REQUIRED_OVER_MODEL, line


# The watchdog (5 ticks by default) trips on this VM's host stalls of 50-60 ms (a C spin loop
# sees them too); this benchmark measures lateness, so it gives the watchdog and the lateness
# limit room.
REALTIME_ARGS = ("--realtime", "--set", "limits.watchdog_ticks=20",
                 "--set", "limits.max_lateness_s=2.0")


REALTIME_RUNS = 3
REQUIRED_FIRST_TEN_S = 0.005


def test_realtime_100hz_tick_lateness(benchmark, tmp_path: Path) -> None:
    """Three ``bench run step-load --realtime`` (the simulated bench served by its child
    process), each between two bare deadline loops; every run within 1 ms of its own floor
    (the loops just before and after it) at p99, and its first ten ticks each within 5 ms."""
    runs: list[tuple[dict, np.ndarray, np.ndarray]] = []  # (summary, lateness, floor)

    def once() -> None:
        for i in range(REALTIME_RUNS):
            before = bare_deadline_loop_lateness()  # the floor just before, in the same run
            out = tmp_path / f"rt-{i}"
            _, summary = _bench_run(out, *REALTIME_ARGS)
            after = bare_deadline_loop_lateness()  # and just after
            lateness = read_recording(out / "run.mcap")["/bench/loop"]
            ticks = lateness["lateness_s"][lateness["closing"] == 0]  # the ticks' rows
            runs.append((summary, ticks, np.concatenate([before, after])))

    benchmark.pedantic(once, rounds=1, iterations=1)
    lines, failures = [], []
    for i, (summary, ticks, floor) in enumerate(runs):
        bench_p99 = summary["loop"]["lateness_p99_s"]
        floor_p99 = float(np.quantile(floor, 0.99))
        first_ten = [round(float(x) * 1e3, 3) for x in ticks[:10]]
        benchmark.extra_info[f"run{i}"] = {
            "bench_p99_ms": round(bench_p99 * 1e3, 3),
            "bench_max_ms": round(summary["loop"]["lateness_max_s"] * 1e3, 3),
            "first_ten_ms": first_ten,
            **{f"bare_loop_{k}": v for k, v in lateness_figures(floor).items()}}
        line = (f"run {i + 1}/{REALTIME_RUNS}: bench run step-load --realtime lateness p99 "
                f"{bench_p99 * 1e3:.3f} ms, max {summary['loop']['lateness_max_s'] * 1e3:.3f} "
                f"ms, first ten ticks {first_ten} ms; a bare deadline loop around it: p99 "
                f"{floor_p99 * 1e3:.3f} ms, max {floor.max() * 1e3:.3f} ms")
        lines.append(line)
        if summary["ticks"] != 500:
            failures.append(f"run {i + 1}: {summary['ticks']} ticks: {summary['reason']}")
        if bench_p99 > floor_p99 + REQUIRED_OVER_FLOOR_S:
            failures.append(f"run {i + 1}: p99 over floor + {REQUIRED_OVER_FLOOR_S * 1e3:g} ms")
        if not (ticks[:10] <= REQUIRED_FIRST_TEN_S).all():
            failures.append(f"run {i + 1}: a first-ten tick over "
                            f"{REQUIRED_FIRST_TEN_S * 1e3:g} ms")
    print("\n".join(lines))
    assert not failures, "; ".join(failures) + "\n" + "\n".join(lines)


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-o", "addopts=", "-q"]))
