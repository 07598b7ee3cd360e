"""The simulated bench in real time as a real bench runs: ``bench sim serve`` in a child process
(its RS485 line on a pty, its drive on ``udp_multicast``) and the hardware backend's drivers
against it, so the run's process holds only the host loop, as on hardware.

The child is started with the run and checked before it: its one ``--json`` line (where it
serves), then every RS485 unit identified and the drive's first frames (the hardware backend's
pre-flight). It is stopped with the run (SIGTERM, then SIGKILL) on every way out, and never
outlives it: it runs in a session of its own (a Ctrl-C at the terminal reaches the run, whose
safe sequence still needs the bench, not the bench), and on Linux the kernel sends it SIGKILL
when the run's process dies (``PR_SET_PDEATHSIG``; a simulation has nothing to stop in order,
and a SIGTERM was once seen not to end it), SIGKILL of the run included. A child that dies
mid-run stops the run (``advance_to`` raises). Its pty link and CAN group are new for every
run: two runs on one host never see each other.
"""

from __future__ import annotations

import dataclasses
import ipaddress
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import deque
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np

from bench.backends.base import Columns
from bench.backends.hardware import HardwareBackend
from bench.backends.plan import BenchPlan
from bench.child_process import die_with_parent
from bench.config import Config, LoadedConfig
from bench.errors import ConfigError
from bench.recording import topics
from drivers.stats import StatsSnapshot

START_TIMEOUT_S = 120.0  # imports, the kernel, the pty: seconds alone, much more on a busy host
STOP_TIMEOUT_S = 10.0  # after SIGTERM, then again after SIGKILL
# bench sim serve's stderr line for an overrun of its world (bench/cli/sim_serve.py)
_OVERRUN = re.compile(r"real-time overrun \((\d+) so far, ([0-9.]+) s of world time skipped, "
                      r"longest lag ([0-9.]+) s\)")


def private_group() -> str:
    """A udp_multicast group of this run alone: 22 random bits from the OS in 239.64.0.0/10
    (administratively scoped; python-can's default groups and the tests' 239.128.0.0/9 apart)."""
    bits = int.from_bytes(os.urandom(4), "big") & 0x3FFFFF
    return str(ipaddress.IPv4Address((239 << 24) | (1 << 22) | bits))


class ServedChild:
    """``bench sim serve`` of a merged config in a child process; both pipes drained."""

    def __init__(self, loaded: LoadedConfig, source: str) -> None:
        self.source = source
        self.group = private_group()
        self.directory = Path(tempfile.mkdtemp(prefix="iwm-served-"))
        self.link = self.directory / "rs485"
        config = self.directory / "config.toml"
        config.write_text(loaded.toml_text)  # the run's merged config, its --set included
        self._first_line: list[str] = []
        self._ready = threading.Event()
        self._stderr: deque[str] = deque(maxlen=20)
        self.overruns, self.skipped_s, self.max_lag_s = 0, 0.0, 0.0
        self.overrun_seen = threading.Event()
        command = [sys.executable, "-m", "bench", "sim", "serve", "--json",
                   "--config", str(config), "--link", str(self.link),
                   "--can-interface", "udp_multicast", "--can-channel", self.group]
        try:
            self.process = subprocess.Popen(
                command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                stderr=subprocess.PIPE, text=True, start_new_session=True,
                preexec_fn=die_with_parent(signal.SIGKILL),  # a prctl call and getppid: no locks
                env={**os.environ, "PYTHONUNBUFFERED": "1"})
        except BaseException:
            shutil.rmtree(self.directory, ignore_errors=True)
            raise
        self._readers = [
            threading.Thread(target=self._read_stdout, args=(self.process.stdout,),
                             name=f"stdout of bench sim serve {self.process.pid}", daemon=True),
            threading.Thread(target=self._read_stderr, args=(self.process.stderr,),
                             name=f"stderr of bench sim serve {self.process.pid}", daemon=True),
        ]
        for reader in self._readers:
            reader.start()

    @property
    def pid(self) -> int:
        return self.process.pid

    def _read_stdout(self, stream: IO[str]) -> None:
        try:
            for line in stream:
                if not self._first_line:
                    self._first_line.append(line)
                    self._ready.set()
        except (OSError, ValueError):
            pass
        finally:
            self._ready.set()  # the end of the stream: the waiter looks at the process

    def _read_stderr(self, stream: IO[str]) -> None:
        try:
            for line in stream:
                self._stderr.append(line.rstrip())
                if match := _OVERRUN.search(line):
                    self.overruns = int(match[1])
                    self.skipped_s, self.max_lag_s = float(match[2]), float(match[3])
                    self.overrun_seen.set()
        except (OSError, ValueError):
            pass

    def wait_ready(self, timeout_s: float = START_TIMEOUT_S) -> dict[str, Any]:
        """Where the child serves (its ``--json`` line); a ``ConfigError`` with its last words
        when it exits first or says nothing within ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while not self._ready.wait(0.1):
            if self.process.poll() is not None or time.monotonic() > deadline:
                break
        if self._first_line:
            try:
                where: dict[str, Any] = json.loads(self._first_line[0])
                return where
            except ValueError:
                pass
        code = self.process.poll()
        state = f"exited with code {code}" if code is not None else \
            f"said nothing within {timeout_s:g} s"
        raise ConfigError(self.source, "bench.backend",
                          f"the simulated bench served in a child process (bench sim serve, "
                          f"pid {self.pid}) {state}: {self.last_words()}")

    def last_words(self) -> str:
        """The child's last stderr line (what went wrong), else its stdout's first."""
        time.sleep(0.05)  # the reader's last lines
        words = [line for line in self._stderr if line.strip()]
        return words[-1] if words else (self._first_line[0].strip() if self._first_line
                                        else "nothing said")

    def failure(self) -> str | None:
        """Why the child is gone (None while it runs)."""
        code = self.process.poll()
        if code is None:
            return None
        how = f"signal {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"
        return f"the served simulated bench (pid {self.pid}) stopped ({how}): {self.last_words()}"

    def stop(self) -> None:
        """SIGTERM, then SIGKILL after ``STOP_TIMEOUT_S``; reaped, its directory removed."""
        try:
            if self.process.poll() is None:
                self.process.terminate()
                try:
                    self.process.wait(timeout=STOP_TIMEOUT_S)
                except subprocess.TimeoutExpired:
                    self.process.kill()
                    self.process.wait(timeout=STOP_TIMEOUT_S)
            for reader in self._readers:
                reader.join(timeout=1.0)
        finally:
            for stream in (self.process.stdout, self.process.stderr):
                if stream is not None:
                    stream.close()
            shutil.rmtree(self.directory, ignore_errors=True)


def hardware_view(config: Config, where: dict[str, Any], group: str) -> Config:
    """The run's config pointed at the served bench: its pty, its sample line, the ptys of the
    instruments on lines of their own, its CAN group."""
    samples = config.rs485.samples.model_copy(
        update={"port": where.get("rs485_samples_path") or config.rs485.samples.port})
    rs485 = config.rs485.model_copy(update={"port": where["rs485_path"], "samples": samples})
    can = config.can.model_copy(update={"interface": "udp_multicast", "channel": group})
    served = where.get("instruments", {})
    instruments = tuple(
        spec.model_copy(update={"port": served[spec.name]["path"]})
        if spec.line == "own" and served.get(spec.name, {}).get("path") else spec
        for spec in config.instruments)
    return config.model_copy(update={"rs485": rs485, "can": can, "instruments": instruments})


def served_plan(plan: BenchPlan, where: dict[str, Any], group: str) -> BenchPlan:
    """The run's bench plan pointed at the served bench (``hardware_view``): the same resolved
    devices, poll plan and budgets; only the ports (its sample line's too) are the child's."""
    config = hardware_view(plan.config, where, group)
    samples = plan.samples
    if samples is not None:
        samples = dataclasses.replace(samples, port=config.rs485.samples.port)
    return dataclasses.replace(plan, config=config, samples=samples)


class ServedSimBackend:
    """The ``sim`` backend in real time: the hardware backend against a served child, given the
    run's bench plan (resolved once: the child's ports are all that change)."""

    name = "sim"

    def __init__(self, plan: BenchPlan, loaded: LoadedConfig) -> None:
        source = plan.source
        self.child = ServedChild(loaded, source)
        self._started = 0.0
        self._overruns_recorded = 0
        try:
            where = self.child.wait_ready()
            served = served_plan(plan, where, self.child.group)
            self.hardware = HardwareBackend(served.config, source, plan=served)
        except BaseException:
            self.child.stop()
            raise
        h = self.hardware
        self.sensor, self.load_controller = h.sensor, h.load_controller
        self.brake_monitor, self.drive, self.samples = h.brake_monitor, h.drive, h.samples
        self.extra_clients = h.extra_clients
        for key, driver in h.instruments.others.items():  # a role without a field: its key
            setattr(self, key, driver)
        self._where = {"rs485": str(self.child.link), "can": f"udp_multicast:{self.child.group}",
                       "served_by": f"bench sim serve (pid {self.child.pid})"}

    def start(self) -> None:
        """Bench time zero (the served world keeps the wall clock by itself). The drive's
        frames sent since the pre-flight (a few hundred: it publishes all the time) are taken
        now, into the driver's state, not by the first tick (25-45 ms of decoding, measured)."""
        self.drive.poll()
        self._started = time.perf_counter()

    def advance_to(self, tick: int) -> None:
        """Nothing to advance; raises once the served bench is gone."""
        if (failure := self.child.failure()) is not None:
            raise RuntimeError(failure)

    def take_ground_truth(self) -> Iterator[tuple[str, Columns]]:
        """No simulation truth crosses the wire; a ``/sim/realtime`` sample when the served
        world reported an overrun since the last call."""
        child = self.child
        if child.overruns == self._overruns_recorded:
            return
        self._overruns_recorded = child.overruns
        stats = self.realtime_stats()
        fields = topics.SIM_REALTIME_SCHEMA.fields
        yield topics.SIM_REALTIME, {"t_s": np.array([time.perf_counter() - self._started]),
                                    **{key: np.array([stats[key]]) for key in fields}}

    def realtime_stats(self) -> dict[str, float]:
        """The served world's overruns as it reported them (``bench sim serve``'s stderr)."""
        child = self.child
        return {"overruns": float(child.overruns), "skipped_s": child.skipped_s,
                "max_lag_s": child.max_lag_s}

    def line_stats(self) -> dict[str, StatsSnapshot]:
        return self.hardware.line_stats()

    def describe(self) -> dict[str, str]:
        return dict(self._where)

    def close(self) -> None:
        try:
            self.hardware.close()
        finally:
            self.child.stop()
