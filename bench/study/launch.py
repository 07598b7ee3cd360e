"""The local cluster, started with the command: its workers forked from one preloaded process.

A worker spawned afresh imports distributed, numpy, scipy, numba and the simulation (about 2 s
of CPU each, at once on a 2-core machine) and then loads the compiled kernels. Instead, the
command starts a ``forkserver`` (:mod:`multiprocessing`) as its first act; the server imports
all that once (:mod:`bench.study.preload`) while the command builds its plan, and every worker
(Dask's ``distributed.worker.multiprocessing-method``) is a fork of it. The server is
single-threaded when it forks (unlike the command, whose threads made a plain ``fork`` hang
once for 116 s). :class:`LocalWorkers` starts the ``LocalCluster`` and its client on a
background thread meanwhile.

The nannies stay (they live in the command's process, not one process each, and restart a lost
worker); the dashboard is off unless asked for (``--dashboard``): it costs the command about
1 s of CPU (bokeh) at start. Workers never outlive the command: each exits when the pipe from
its nanny closes (Dask's own watch, SIGKILL of the command included), and the server exits when
the last of its clients has gone.
"""

from __future__ import annotations

import contextlib
import logging
import math
import multiprocessing
import multiprocessing.forkserver
import os
import signal
import threading
import time
from collections.abc import Iterator
from typing import Any

from bench.study.tuning import OWN_WORKER_ENV

PRELOAD = "bench.study.preload"
START_METHOD = {"distributed.worker.multiprocessing-method": "forkserver"}
# Dask's nanny sets these before it starts a worker (distributed.nanny.pre-spawn-environ); a
# forked worker inherits the server's, so the server gets them before it imports numpy.
ONE_THREAD_MATHS = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
# Generous comm timeouts: on a loaded machine a starved event loop must not read as a lost peer.
# The workers' statistical profiler (a thread that samples the running task's stack every 10 ms,
# for the dashboard's profile page) is off in a local cluster: it takes the GIL from the points.
DASK_CONFIG: dict[str, Any] = {
    "distributed.comm.timeouts.connect": "120s", "distributed.comm.timeouts.tcp": "600s",
    "distributed.worker.profile.enabled": False}


def start_forkserver() -> None:
    """Start the preloading fork server now, if it is not running (it preloads in its own
    process: this returns at once). Its workers ignore SIGINT: started with SIGINT ignored, the
    server keeps it ignored for its children (an ignored signal survives exec), so Ctrl-C at a
    terminal reaches only the command, which cancels the work and closes the cluster. Call it
    from a thread that lives as long as the process (the main thread): the server ends when the
    thread that started it does (``bench.child_process.exit_with_parent``)."""
    os.environ.update(ONE_THREAD_MATHS)
    multiprocessing.set_forkserver_preload([PRELOAD])
    with _sigint_ignored():
        multiprocessing.forkserver.ensure_running()


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class LocalWorkers:
    """A ``LocalCluster`` of ``workers`` processes and its client, started on a background
    thread from the moment this is made; :meth:`client` waits for them."""

    def __init__(self, workers: int, *, dashboard: bool = False) -> None:
        self.workers = workers
        self.dashboard = dashboard
        self.requested = time.perf_counter()
        self.ready = math.nan
        self._cluster: Any = None
        self._client: Any = None
        self._error: BaseException | None = None
        self._closer: threading.Thread | None = None
        start_forkserver()
        self._thread = threading.Thread(target=self._start, name="bench-study-cluster",
                                        daemon=True)
        self._thread.start()

    @property
    def start_s(self) -> float:
        """From the request to a cluster with every worker connected."""
        return self.ready - self.requested

    def _start(self) -> None:
        try:
            import dask
            from distributed import Client, LocalCluster

            with dask.config.set({**DASK_CONFIG, **START_METHOD}):
                self._cluster = LocalCluster(
                    n_workers=self.workers, threads_per_worker=1, processes=True,
                    host="127.0.0.1",
                    dashboard_address="127.0.0.1:0" if self.dashboard else None,
                    silence_logs=logging.ERROR, env={OWN_WORKER_ENV: "1"})
                self._client = Client(self._cluster)
        except BaseException as exc:  # handed to the thread that waits (client())
            self._error = exc
        self.ready = time.perf_counter()

    def client(self) -> Any:
        """The connected client, once every worker is up; the start's own error if it failed."""
        self._thread.join()
        if self._error is not None:
            raise self._error
        return self._client

    def close_soon(self) -> None:
        """Close on a background thread (the workers stop while the command writes its
        report); :meth:`close` then waits for it."""
        if self._closer is None:
            self._closer = threading.Thread(target=self._close, name="bench-study-close",
                                            daemon=True)
            self._closer.start()

    def close(self) -> None:
        """Close the client and the cluster (waits for a start still under way)."""
        self.close_soon()
        assert self._closer is not None
        self._closer.join()

    def _close(self) -> None:
        self._thread.join()
        try:
            if self._client is not None:
                self._client.close()
        finally:
            if self._cluster is not None:
                self._cluster.close()

