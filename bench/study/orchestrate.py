"""A whole study: validate, plan, skip what ``--out`` already holds, run the rest, report."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq

from bench.errors import RunAborted
from bench.recording.durable_file import storage_fault_text
from bench.study.launch import LocalWorkers, start_forkserver
from bench.study.plan import Plan, resolve
from bench.study.progress import Progress
from bench.study.runner import Announce, ClusterOptions, RunStats, run_tasks
from bench.study.spec import load_study
from bench.study.store import (
    RESULTS,
    STUDY_JSON,
    ResultsCannotGrow,
    Store,
    counts,
    prepare_out,
    write_study_json,
)


@dataclass
class StudyResult:
    """What a ``bench study`` invocation did, and what ``study.json`` now says."""

    out: Path
    plan: Plan
    stats: RunStats
    info: dict[str, Any]

    @property
    def complete(self) -> bool:
        return self.info["status"] == "complete"


def default_out(name: str) -> Path:
    """``runs/studies/<name>``: the same command run again resumes there."""
    return Path("runs") / "studies" / name


def run_study(study_file: Path, out: Path | None = None,
              options: ClusterOptions | None = None, *, retry_failed: bool = False,
              announce: Announce = print, progress: bool = True,
              started: float | None = None) -> StudyResult:
    """Run ``study_file`` into ``out``. Bad input raises ConfigError (exit 3) before any work;
    on KeyboardInterrupt the received rows are kept and ``study.json`` says "interrupted".
    A local cluster's workers start (:mod:`bench.study.launch`) as soon as the study is known
    to have work, while the rest is read; ``started``: when the command began (its wall_s)."""
    started = time.perf_counter() if started is None else started
    options = options or ClusterOptions()
    if options.scheduler is None:
        start_forkserver()  # its preload runs in its own process while this one plans
    study = load_study(study_file)
    plan = resolve(study)
    out = out if out is not None else default_out(study.name)
    previous = prepare_out(out, plan)
    store = Store(out, plan)
    if previous is None:  # marked as this study's directory first: a stopped study resumes
        try:
            write_study_json(out, plan, {"status": "running"})
        except OSError as exc:
            raise RunAborted(f"{out}: cannot write {STUDY_JSON}: "
                             f"{storage_fault_text(exc, out / STUDY_JSON)}") from None
    done = store.done(retry_failed)
    todo = [t for t in plan.tasks if t.key not in done]
    reused = len(plan.tasks) - len(todo)
    announce(f"study {study.name}: {len(plan.points)} points x {study.section.seeds} seeds = "
             f"{len(plan.tasks)} tasks ({study.run}); {reused} already in {out}, "
             f"{len(todo)} to compute")
    local = LocalWorkers(options.local_workers, dashboard=options.dashboard) \
        if todo and options.scheduler is None else None
    bar = Progress(study.name, len(plan.tasks), reused) if progress else None
    stats = RunStats()
    report_imports = threading.Thread(target=_import_report, name="bench-study-report-imports",
                                      daemon=True)
    try:
        if todo:
            # the report's imports while this process waits for its workers: it is idle then,
            # and once they compute, a core taken from them slows them
            report_imports.start()
            stats = run_tasks(plan, store, todo, options, announce=announce,
                              on_row=bar.update if bar is not None else lambda _r: None,
                              local=local)
        if local is not None:
            local.close_soon()  # the workers stop while the results are written
        if bar is not None and todo:
            bar.close()
        report_started = time.perf_counter()
        if report_imports.ident is None:  # nothing was computed: not started yet
            report_imports.start()
        return _finish(plan, store, out, previous, stats, reused, report_started, started,
                       report_imports)
    finally:
        if local is not None:
            local.close()


def _finish(plan: Plan, store: Store, out: Path, previous: dict[str, Any] | None,
            stats: RunStats, reused: int, report_started: float, started: float,
            report_imports: threading.Thread) -> StudyResult:
    """``results.parquet``, the report and ``study.json`` of a run that has ended."""
    if stats.storage_fault is not None:  # results.parquet and study.json could not grow either
        raise RunAborted(f"{out}: the study's results cannot grow: {stats.storage_fault}; "
                         f"{store.written} of {len(plan.tasks)} rows are kept: free some space "
                         "and run the same command again to resume")
    report_imports.join()
    frame = store.table().to_pandas()
    c = counts(store.table().to_pylist(), plan)
    complete = c["missing"] == 0
    info: dict[str, Any] = {
        "status": "complete" if complete else "interrupted",
        "lost": stats.lost,  # why Dask could not finish some tasks, if it could not
        "counts": {**c, "computed": stats.computed, "reused": reused,
                   "motor_runs": stats.motor_runs},
        "wall_s": time.perf_counter() - started,
        "startup_s": stats.startup_s,  # what the study waited for its warmed workers
        "cluster_start_s": stats.cluster_start_s,  # a local cluster: its start to ready
        "compute_s": stats.compute_s,  # first submission to the last row
        "cluster": stats.cluster or (previous or {}).get("cluster", {}),
        "results": RESULTS,
    }
    try:
        store.consolidate()  # every received row, in results.parquet too
        if complete:
            from bench.study.report import write_report

            info["report"] = write_report(out, plan, frame, info).name
        info["report_s"] = time.perf_counter() - report_started  # consolidate and report
        info["wall_s"] = time.perf_counter() - started
        write_study_json(out, plan, info)
    except (OSError, ResultsCannotGrow) as exc:
        fault = exc.fault if isinstance(exc, ResultsCannotGrow) else \
            storage_fault_text(exc, out / RESULTS)
        raise RunAborted(f"{out}: the study's results cannot be written: {fault}; its rows so "
                         "far are kept: free some space and run the same command again") from None
    return StudyResult(out, plan, stats, info)


def _import_report() -> None:
    """What the report needs (pandas, matplotlib with its file-only backend), imported ahead."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot
    import pandas  # noqa: F401

    import bench.study.report  # noqa: F401


def read_results(out: Path) -> Any:
    """``results.parquet`` of a study directory as a pyarrow Table."""
    return pq.read_table(out / RESULTS)
