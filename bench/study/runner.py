"""Run a study's missing tasks on Dask: a local cluster of processes, or a dask.distributed one.

Scheduling, transport and retries are Dask's: every chunk of points is a ``client.submit``
(:func:`chunk_size`: a point costs tens of milliseconds, Dask a few per task); a vibration
chunk depends on the future of its shared motor run (computed once, its torque trace moved to
whichever worker needs it); a worker lost mid-study has its tasks rescheduled by the scheduler.
Rows are stored as they arrive (:class:`bench.study.store.Store`), the first at once, then
flushed every ``flush_s``; Ctrl-C cancels what is left and keeps every row received.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import signal
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from concurrent.futures import CancelledError
from dataclasses import dataclass, field
from typing import Any

from bench.errors import ConfigError
from bench.study.launch import DASK_CONFIG, START_METHOD, LocalWorkers
from bench.study.plan import Plan, Task
from bench.study.points import Row, motor_trace, run_points, warm_up
from bench.study.store import ResultsCannotGrow, Store

Announce = Callable[[str], None]
CONNECT_TIMEOUT_S = 10.0
CHUNKS_PER_WORKER = 16  # Dask tasks per worker, at least (see chunk_size)
MAX_CHUNK = 16  # points per Dask task, at most
RETRIES = 2  # a task that errs in Dask itself (its worker died too often, ...) is tried again


@dataclass(frozen=True)
class ClusterOptions:
    """``workers``: local worker processes (default: one per core); ``scheduler``: the address
    of an existing dask.distributed scheduler (its workers must have the package installed)."""

    workers: int | None = None
    scheduler: str | None = None
    dashboard: bool = False  # the local cluster's dashboard (it costs the start about 1 s)

    @property
    def local_workers(self) -> int:
        return self.workers or os.cpu_count() or 1


@dataclass
class RunStats:
    """What one invocation did."""

    computed: int = 0
    failed: int = 0
    motor_runs: int = 0
    wall_s: float = 0.0
    startup_s: float = 0.0  # what the command waited for its warmed workers (or connection)
    cluster_start_s: float = 0.0  # a local cluster: from its start (with the command) to ready
    compute_s: float = 0.0  # first submission to the last row
    interrupted: bool = False
    lost: str = ""  # why Dask could not finish (a lost scheduler): those tasks are missing
    storage_fault: str | None = None  # the results could not grow (a full disk): stopped
    cluster: dict[str, Any] = field(default_factory=dict)


class _DistributedCancelRace(logging.Filter):
    """Drops one known traceback of distributed 2026.11 (``distributed.utils.sync``'s
    ``cancel`` reads its ``future`` before the coroutine set it, a NameError that tornado logs
    when Ctrl-C cancels a call that had not started): nothing of ours failed, the study's own
    interruption is reported by the study."""

    def filter(self, record: logging.LogRecord) -> bool:
        error = record.exc_info[1] if record.exc_info else None
        return not (isinstance(error, NameError) and "'future'" in str(error)
                    and any(frame.name == "cancel" and frame.filename.endswith(
                        "distributed/utils.py") for frame in _frames(record)))


def _frames(record: logging.LogRecord) -> list[Any]:
    import traceback

    if not record.exc_info:  # None, or False (``logger.error(msg, exc_info=False)``)
        return []
    return list(traceback.extract_tb(record.exc_info[2]))


@contextlib.contextmanager
def dask_client(options: ClusterOptions, announce: Announce,
                local: LocalWorkers | None = None) -> Iterator[Any]:
    """A connected ``distributed.Client``; a local cluster is started and closed here, or
    ``local``'s client used (its owner closes it)."""
    import dask

    race = _DistributedCancelRace()
    tornado_log = logging.getLogger("tornado.application")
    tornado_log.addFilter(race)
    try:
        if options.scheduler is not None:
            with dask.config.set(DASK_CONFIG):
                yield from _remote_client(options.scheduler, announce)
            return
        owned = local is None
        local = local or LocalWorkers(options.local_workers, dashboard=options.dashboard)
        try:
            client = local.client()
            # a nanny restarting a lost worker forks it from the server too
            with dask.config.set({**DASK_CONFIG, **START_METHOD}):
                announce(f"local Dask cluster: {local.workers} worker process"
                         f"{'es' if local.workers > 1 else ''}"
                         + (f"; dashboard {client.dashboard_link}" if options.dashboard else ""))
                yield client
        finally:
            if owned:
                local.close()
    finally:
        tornado_log.removeFilter(race)


def _remote_client(scheduler: str, announce: Announce) -> Iterator[Any]:
    from distributed import Client

    try:
        client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise ConfigError(f"--scheduler {scheduler}", None, f"cannot connect: {exc}") from None
    try:
        announce(f"scheduler {scheduler}, {len(client.scheduler_info().get('workers', {}))} "
                 f"workers; dashboard {client.dashboard_link}")
        yield client
    finally:
        client.close()


def _interrupt(_signum: int, _frame: Any) -> None:
    raise KeyboardInterrupt


def _sigterm_interrupts() -> Any:
    """SIGTERM stops a study like Ctrl-C (rows kept); returns the previous handler."""
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, _interrupt)


def _error_row(task: Task, exc: BaseException) -> Row:
    return {"point": task.point, "seed": task.seed, "key": task.key, "metrics": {},
            "wall_s": float("nan"), "worker": "", "error": f"{type(exc).__name__}: {exc}"}


def small_study_note(tasks: int, workers: int, startup_s: float) -> str:
    """Why a study with fewer tasks than its workers' chunks still runs on worker processes."""
    return (f"{tasks} task{'s' if tasks != 1 else ''}, few for {workers} worker process"
            f"{'es' if workers != 1 else ''}: a local cluster all the same, its workers started "
            "with the command while it planned, forked from one preloaded process "
            f"(start-up {startup_s:.1f} s); the points hold the GIL for "
            "much of their time (numpy and Python between the compiled kernels), so threads "
            "would not run them side by side")


def chunk_size(tasks: int, workers: int, run: str) -> int:
    """Tasks per Dask task: enough that Dask's few milliseconds per task are lost in the work,
    few enough that every worker gets ``CHUNKS_PER_WORKER`` of them (the last ones finish
    together); a ``bench`` point (a whole simulated bench run, seconds) is one task by itself."""
    if run == "bench":
        return 1
    return max(1, min(MAX_CHUNK, tasks // (max(1, workers) * CHUNKS_PER_WORKER)))


def chunks(tasks: list[Task], size: int) -> list[list[Task]]:
    """``tasks`` in runs of at most ``size`` that share one motor run (in their order)."""
    groups: dict[str, list[Task]] = {}
    for task in tasks:
        groups.setdefault(task.motor_key, []).append(task)
    return [group[i:i + size] for group in groups.values() for i in range(0, len(group), size)]


def submit_tasks(client: Any, tasks: list[Task], size: int) -> tuple[
        dict[str, list[Task]], dict[str, Any], dict[str, int]]:
    """Submit every task in chunks of ``size`` (and each shared motor run once); returns the
    chunks and the futures by Dask key, and how many chunks need each motor run."""
    token = uuid.uuid4().hex[:8]
    motors: dict[str, Any] = {}
    users: dict[str, int] = {}
    by_key: dict[str, list[Task]] = {}
    futures: dict[str, Any] = {}
    for chunk in chunks(tasks, size):
        first = chunk[0]
        trace = None
        if first.run == "vibration":
            if first.motor_key not in motors:
                motors[first.motor_key] = client.submit(
                    motor_trace, first, key=f"motor-{first.motor_key}-{token}", retries=RETRIES)
            trace = motors[first.motor_key]
            users[first.motor_key] = users.get(first.motor_key, 0) + 1
        name = f"points-{first.key}-{token}"
        futures[name] = client.submit(run_points, chunk, trace, key=name, retries=RETRIES)
        by_key[name] = chunk
    return by_key, futures | {f"motor-{k}": f for k, f in motors.items()}, users


def run_tasks(plan: Plan, store: Store, tasks: list[Task], options: ClusterOptions, *,
              announce: Announce, on_row: Callable[[dict[str, Any]], None],
              flush_s: float = 2.0, local: LocalWorkers | None = None) -> RunStats:
    """Compute ``tasks`` on Dask into ``store`` (on ``local`` if the command started its
    cluster already: the command closes it). KeyboardInterrupt keeps every received row."""
    owned = options.scheduler is None and local is None
    if owned:
        local = LocalWorkers(options.local_workers, dashboard=options.dashboard)
    try:
        return _run_tasks(plan, store, tasks, options, announce, on_row, flush_s, local)
    finally:
        if owned and local is not None:
            local.close()


def _run_tasks(plan: Plan, store: Store, tasks: list[Task], options: ClusterOptions,
               announce: Announce, on_row: Callable[[dict[str, Any]], None], flush_s: float,
               local: LocalWorkers | None) -> RunStats:
    from distributed import as_completed

    stats = RunStats()
    started = time.perf_counter()
    with dask_client(options, announce, local) as client:
        info = client.scheduler_info()
        stats.cluster = {"scheduler": options.scheduler or "local",
                         "address": info.get("address", ""),
                         "workers": len(info.get("workers", {})),
                         "dashboard": client.dashboard_link
                         if options.scheduler is not None or options.dashboard else ""}
        client.run(warm_up, tasks[0])
        stats.startup_s = time.perf_counter() - started
        if local is not None:
            stats.cluster_start_s = time.perf_counter() - local.requested
        if options.scheduler is None and len(tasks) < stats.cluster["workers"] * CHUNKS_PER_WORKER:
            announce(small_study_note(len(tasks), stats.cluster["workers"], stats.startup_s))
        compute_started = time.perf_counter()
        size = chunk_size(len(tasks), stats.cluster["workers"], plan.study.run)
        by_key, futures, users = submit_tasks(client, tasks, size)
        point_futures = [f for k, f in futures.items() if k in by_key]
        stats.motor_runs = len(futures) - len(point_futures)
        last_flush = -math.inf  # the first rows are on disk at once, then every flush_s
        previous_term = _sigterm_interrupts()
        try:
            for future in as_completed(point_futures):
                chunk = by_key[future.key]
                try:
                    rows = future.result()
                except CancelledError as exc:  # not the points' fault: they stay missing
                    stats.lost = stats.lost or str(exc).splitlines()[0]
                    continue
                except Exception as exc:  # the motor run failed, or Dask gave up on it
                    rows = [_error_row(task, exc) for task in chunk]
                for row in rows:
                    rec = store.add(row)
                    stats.computed += 1
                    stats.failed += bool(rec["error"])
                    on_row(rec)
                motor_key = chunk[0].motor_key
                if motor_key:
                    users[motor_key] -= 1
                    if users[motor_key] == 0:  # no one needs this torque trace any more
                        futures.pop(f"motor-{motor_key}", None)
                futures.pop(future.key, None)
                if time.perf_counter() - last_flush >= flush_s:
                    store.flush()
                    last_flush = time.perf_counter()
        except KeyboardInterrupt:
            stats.interrupted = True
            client.cancel(list(futures.values()))
        except ResultsCannotGrow as exc:  # stop: what is computed could not be kept
            stats.storage_fault = exc.fault
            client.cancel(list(futures.values()))
        finally:
            if previous_term is not None:
                signal.signal(signal.SIGTERM, previous_term)
            try:
                store.flush()
            except ResultsCannotGrow as exc:
                stats.storage_fault = stats.storage_fault or exc.fault
            stats.compute_s = time.perf_counter() - compute_started
            stats.wall_s = time.perf_counter() - started
    return stats
