"""What one point runs, on a worker: ``vibration``, ``motor`` or ``bench``, and its metrics.

* ``vibration``: the pure motor model's step-load run (:func:`motor_trace`, shared by every
  point that differs only in road or vehicle), then ``bench replay``'s two scenarios on a seeded
  road (:func:`bench.replay.replay.replay_trace`, metrics of :func:`sim.vibration.metrics`).
* ``motor``: the pure model's step-load metrics (``bench sim step-load``'s, from the ground truth).
* ``bench``: the simulated bench on the virtual clock (``bench run step-load``, run in the
  worker's own process: :func:`bench.session.bench_run.execute`), its metrics.

A point never raises: an error becomes the row's ``error`` (the study goes on). Metrics are flat
``{name: float}``: nested keys joined with dots, NaN where a value is undefined.
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from bench.config import Config
from bench.study.metrics import SIGNAL_FIELDS, flatten
from bench.study.plan import Task
from bench.study.tuning import tune_worker

FloatArray = npt.NDArray[np.float64]
MotorTrace = tuple[FloatArray, FloatArray]  # (t_s, te_nm) of the pure model's run
Row = dict[str, Any]


def motor_trace(task: Task) -> MotorTrace:
    """The pure model's step-load run of a vibration task's configuration: ``(t_s, te_nm)``.
    Its sensor-noise seed is ``bench.seed`` (0 without a [bench] table); the road seed is the
    task's."""
    tune_worker()
    from sim.step_load import simulate_step_load
    from sim.world import WorldParameters

    config = task.config
    assert config.protocol is not None
    p = config.protocol
    seed = config.bench.seed if config.bench is not None else 0
    run = simulate_step_load(WorldParameters.from_config(config), p.speed_reference_rad_s,
                             p.load_torque_nm, p.step_time_s, p.duration_s, seed=seed)
    return run["t_s"], run["te_nm"]


def vibration_metrics(task: Task, trace: MotorTrace) -> dict[str, float]:
    """Both scenarios of ``bench replay`` for the trace (uniform at the control rate, so used as
    it is, as ``bench replay --torque truth`` does), the task's road, vehicle and seed; the
    metrics of :func:`sim.vibration.metrics`."""
    from sim.quarter_car import QuarterCarParams
    from sim.vibration import RoadSpec, peak_growth_pct, run_scenarios
    from sim.vibration import metrics as scenario_metrics

    r = task.replay
    assert task.config.vehicle is not None
    params = QuarterCarParams.from_vehicle(task.config.vehicle)
    road = RoadSpec(road_class=r.road_class, speed_m_s=r.speed_m_s, seed=task.seed)
    scenarios = run_scenarios(params, trace[0], trace[1], road, r.ripple_only)
    summary = scenario_metrics(scenarios, (r.early_s, r.late_s), r.half_width_s)
    t = scenarios.t
    middle, half = (t[0] + t[-1]) / 2.0, (t[-1] - t[0]) / 2.0
    metrics: dict[str, float] = {}
    for name, signal in summary["signals"].items():
        for field in SIGNAL_FIELDS:
            metrics[f"{name}.{field}"] = _number(signal[field])
        whole = peak_growth_pct(t, scenarios.without.signal(name),
                                scenarios.with_ripple.signal(name), (middle,), half)
        metrics[f"{name}.peak_growth_pct"] = _number(next(iter(whole.values())))
        early, late = (signal["peak_growth_pct"].get(f"{c:g}") for c in (r.early_s, r.late_s))
        metrics[f"{name}.peak_growth_pct.early"] = _number(early)
        metrics[f"{name}.peak_growth_pct.late"] = _number(late)
    for table in ("road_holding", "comfort", "psd"):
        metrics.update(flatten(summary[table], f"{table}."))
    metrics["road.rms_m"] = summary["road"]["rms_m"]
    metrics.update(flatten({k: v for k, v in summary["torque"].items() if k != "ripple_only"},
                           "torque."))
    return metrics


def motor_metrics(task: Task) -> dict[str, float]:
    """The pure model's step-load metrics (``bench sim step-load``), ground truth."""
    from bench.analysis.step_load import step_load_metrics
    from sim.step_load import simulate_step_load
    from sim.world import WorldParameters

    p = task.config.protocol
    assert p is not None
    run = simulate_step_load(WorldParameters.from_config(task.config), p.speed_reference_rad_s,
                             p.load_torque_nm, p.step_time_s, p.duration_s, seed=task.seed)
    return flatten(step_load_metrics(run["t_s"], run["omega_rad_s"], run["te_nm"],
                                     step_time_s=p.step_time_s,
                                     speed_reference_rad_s=p.speed_reference_rad_s,
                                     load_torque_nm=p.load_torque_nm))


def bench_metrics(task: Task) -> dict[str, float]:
    """``bench run step-load`` on the simulated bench (virtual clock) with this configuration
    and ``bench.seed`` = the task's seed: its metrics, ``passed`` (acceptance checks) and
    ``ticks``. The run is the command's own (:func:`bench.session.bench_run.execute`) in this
    process, on this thread (a Dask worker's): the loop installs no signal handler, so it needs
    no main thread and no subprocess; an aborted run or a refused configuration is a failed
    point. The recording goes to a temporary directory, removed afterwards."""
    import tomli_w

    from bench.errors import BenchError
    from bench.session.bench_run import execute

    config = task.config
    assert config.protocol is not None
    protocol = config.protocol.model_dump(mode="json")
    overrides = (*task.config_overrides,
                 *(f"protocol.{k}={_toml(v)}" for k, v in protocol.items()),
                 f"bench.seed={task.seed}", f"can.channel=study-{task.key}")
    with tempfile.TemporaryDirectory(prefix="bench-study-") as tmp:
        path = Path(tmp) / "point.toml"
        path.write_text(tomli_w.dumps(config.model_dump(mode="json", exclude_none=True)))
        try:
            result, _ = execute("step-load", config_path=path, overrides=overrides,
                                out=Path(tmp) / "run", signals=False)
        except BenchError as exc:  # a refused configuration: the command's one line
            raise RuntimeError(f"bench run step-load exited {int(exc.exit_code)}: {exc}") from None
        summary = result.summary_data
        if summary is None:
            raise RuntimeError("bench run step-load wrote no summary")
    if summary["status"] == "abort":  # the supervisor stopped it: no measurement
        raise RuntimeError(f"bench run aborted: {summary['reason']}")
    return {**flatten(summary["metrics"]), "passed": float(summary["passed"]),
            "ticks": float(summary["ticks"])}


def _toml(value: Any) -> str:
    import tomli_w

    return tomli_w.dumps({"v": value}).removeprefix("v = ").strip()


def _number(value: Any) -> float:
    return math.nan if value is None else float(value)


def _worker_name() -> str:
    """The Dask worker's address, or "local" outside a worker (distributed never imported
    for it: a plain loop does not pay its import)."""
    distributed = sys.modules.get("distributed")
    if distributed is None:
        return "local"
    try:
        return str(distributed.get_worker().address)
    except ValueError:
        return "local"


def _row(task: Task, compute: Callable[[], dict[str, float]]) -> Row:
    started = time.perf_counter()
    try:
        metrics, error = compute(), None
    except Exception as exc:  # a failing point is recorded, never stops the study
        metrics = {}
        error = f"{type(exc).__name__}: {exc}".strip() or traceback.format_exc(limit=1)
    return {"point": task.point, "seed": task.seed, "key": task.key, "metrics": metrics,
            "wall_s": time.perf_counter() - started, "worker": _worker_name(), "error": error}


def run_point(task: Task, trace: MotorTrace | None = None) -> Row:
    """One task's result row: ``point, seed, key, metrics, wall_s, worker, error``."""
    tune_worker()  # a worker started (or restarted) by a Dask nanny: see bench.study.tuning
    if task.run == "vibration":
        assert trace is not None
        return _row(task, lambda: vibration_metrics(task, trace))
    if task.run == "motor":
        return _row(task, lambda: motor_metrics(task))
    return _row(task, lambda: bench_metrics(task))


def run_points(tasks: list[Task], trace: MotorTrace | None = None) -> list[Row]:
    """The result rows of a chunk of tasks (one Dask task), in order."""
    return [run_point(task, trace) for task in tasks]


def warm_up(task: Task | None = None) -> None:
    """Ready a worker before timing starts: its process tuned (:mod:`bench.study.tuning`), what
    a point needs imported, and, given the study's first task, the compiled kernels loaded
    (:func:`warm_kernels`; in a worker forked from the preloaded server they already are)."""
    tune_worker()
    if task is None or task.run == "bench" or task.config.motor is None:
        return
    warm_kernels(task.config, vibration=task.run == "vibration")


def warm_kernels(config: Config, *, vibration: bool) -> None:
    """Load the compiled kernels (numba's cache) by a 0.1 s version of the configuration's
    motor run and, for ``vibration``, its quarter-car pair (a fresh process otherwise pays
    about 0.6 s of that inside its first two points)."""
    from sim.step_load import simulate_step_load
    from sim.vehicle import QuarterCarParams
    from sim.vibration import RoadSpec, metrics, run_scenarios
    from sim.world import WorldParameters

    run = simulate_step_load(WorldParameters.from_config(config), 10.0, 1.0,
                             step_time_s=0.05, duration_s=0.1)
    if vibration and config.vehicle is not None:
        wheel = QuarterCarParams.from_vehicle(config.vehicle)
        metrics(run_scenarios(wheel, run["t_s"], run["te_nm"], RoadSpec()), (0.02, 0.08), 0.01)
