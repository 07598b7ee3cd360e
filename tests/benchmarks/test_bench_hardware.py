"""Benchmark (``make bench``): the hardware backend against ``bench sim serve`` in another
process, as on a real bench. Requirement (issue 12): tick lateness p99 <= 5 ms and each of the
first ten ticks <= 5 ms, printed beside a bare Python deadline loop's lateness measured in the
same run (the machine's floor: this VM's host stalls show up there too). With the sensor's
high-rate samples on (issue 16): its buffer read at 2 kHz on the served bench's second line at
921600 baud, the port layout of the default preset, and every sample recorded."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from bench.recording import read_recording
from tests.benchmarks.floor import bare_deadline_loop_lateness, lateness_figures
from tests.served_bench import hardware_config, serve, with_own_sample_line

REQUIRED_P99_S = 0.005
REQUIRED_FIRST_TEN_S = 0.005


def test_hardware_backend_tick_lateness(benchmark, tmp_path: Path) -> None:
    results: list[tuple[dict, np.ndarray]] = []
    floors: list[np.ndarray] = []
    samples: list[tuple[int, int]] = []  # (recorded, missed) per run
    with serve(tmp_path) as (link, group):
        config = with_own_sample_line(hardware_config(tmp_path, link, group), link)

        def once() -> None:
            out = tmp_path / f"run-{len(results)}"
            floors.append(bare_deadline_loop_lateness())
            done = subprocess.run(
                [sys.executable, "-m", "bench", "run", "step-load", "--config", str(config),
                 "--out", str(out), "--json"], cwd=tmp_path, capture_output=True, text=True,
                timeout=120)
            assert done.returncode == 0, done.stderr
            summary = json.loads((out / "summary.json").read_text())
            recording = read_recording(out / "run.mcap")
            lateness = recording["/bench/loop"]["lateness_s"]
            index = recording["/bench/sensor_samples"]["sample_index"]
            samples.append((int(index.size), int((np.diff(index) - 1).sum())))
            results.append((summary, lateness))
            floors.append(bare_deadline_loop_lateness())

        benchmark.pedantic(once, rounds=1, iterations=1)
    summary, lateness = results[0]
    floor = np.concatenate(floors)
    first_ten = lateness[:10]
    bench = lateness_figures(lateness)
    bare = lateness_figures(floor)
    benchmark.extra_info.update({f"bench_{k}": v for k, v in bench.items()})
    benchmark.extra_info.update({f"bare_loop_{k}": v for k, v in bare.items()})
    benchmark.extra_info["first_ten_ms"] = [round(float(x) * 1e3, 3) for x in first_ten]
    line = (f"hardware backend vs bench sim serve: lateness p99 {bench['p99_ms']:.3f} ms, max "
            f"{bench['max_ms']:.3f} ms, first ten ticks {benchmark.extra_info['first_ten_ms']} "
            f"ms; a bare deadline loop in the same run: p99 {bare['p99_ms']:.3f} ms, max "
            f"{bare['max_ms']:.3f} ms; sensor samples recorded {samples[0][0]}, missed "
            f"{samples[0][1]}")
    print(line)
    benchmark.extra_info["sensor_samples"] = samples[0]
    assert summary["status"] == "success" and summary["ticks"] == 500, summary["reason"]
    assert float(np.quantile(lateness, 0.99)) <= REQUIRED_P99_S, line
    assert (first_ten <= REQUIRED_FIRST_TEN_S).all(), line
    assert samples[0][0] >= 0.99 * 2000.0 * summary["duration_s"], line  # 2 kHz, all of it
    assert samples[0][1] == 0, line
