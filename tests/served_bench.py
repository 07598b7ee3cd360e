"""``bench sim serve`` in another process and the example hardware config pointed at it: the
hardware backend's counterpart for tests and benchmarks (nothing simulated in the run's own
process)."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from bench.recording import read_recording
from tests.conftest import unique_multicast_group
from tests.processes import Child

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "configs" / "bench" / "hardware-example.toml"
# Generous limits: the tests are about the backend, not about this VM's host stalls (a 7.7 s one
# was seen at load 21 on its 2 cores: long enough for a 2 s drive heartbeat to latch a fault).
HEARTBEAT = ("--set", "can.heartbeat_timeout_s=15.0")
# Its start-up (imports, the JIT, the pty, the multicast socket) takes a few seconds alone and
# 27 s was measured at load 12; only a bench that never comes up waits this long.
START_TIMEOUT_S = 120.0


# The lateness limit of a shipped-limit test whose subject is not the host's timing (alarms
# across runs, the fault kinds): on this VM the pty's round trips reached p99 3-6 ms in some
# hours (a bare echo; 30-60 us in others), each transaction of a tick then took ~0.5 ms more,
# the ~7 ms of wire time of a tick went over its 10 ms, and runs fell 0.1 s behind and tripped
# "host stall" in 3 of 3 tries. The watchdog and the drive's heartbeat stay as shipped.
NOT_ABOUT_TIMING_LATENESS_S = 1.0


def hardware_config(tmp_path: Path, port: Path, group: str, *, shipped: bool = False,
                    max_lateness_s: float | None = None) -> Path:
    """The example hardware config on the served pty and multicast group; its limits relaxed
    for this VM's host stalls unless ``shipped``; ``max_lateness_s`` instead of the shipped
    0.1 s if given."""
    text = EXAMPLE.read_text()
    replacements = {
        '"../motor/hub72v.toml"': f'"{REPO / "configs/motor/hub72v.toml"}"',
        '"../vehicle/paper.toml"': f'"{REPO / "configs/vehicle/paper.toml"}"',
        'port = "/dev/ttyUSB0"': f'port = "{port}"',
        'interface = "socketcan"': 'interface = "udp_multicast"',
        'channel = "can0"': f'channel = "{group}"',
        "watchdog_ticks = 5": "watchdog_ticks = 50\nload_controller_stale_ticks = 100\n"
                              "brake_monitor_stale_ticks = 100",
        "max_lateness_s = 0.1": "max_lateness_s = 5.0",
        # the served bench's motor is a fixed DUT (a hardware run needs one), its sensor's
        # calibration never runs out in these tests
        '# dut_serial = "M-0017"': 'dut_serial = "SERVED-0001"',
        "due = 2027-06-30": "due = 2099-12-31",
    }
    if shipped:
        del replacements["watchdog_ticks = 5"], replacements["max_lateness_s = 0.1"]
        if max_lateness_s is not None:
            replacements["max_lateness_s = 0.1"] = f"max_lateness_s = {max_lateness_s}"
    for old, new in replacements.items():
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = tmp_path / "hardware.toml"
    path.write_text(text)
    return path



def with_own_sample_line(config: Path, link: Path) -> Path:
    """``config`` with the sensor's 2 kHz samples on their own served port at 921600 baud, as
    the sim preset has them (``bench sim serve`` serves that line at ``LINK-samples``)."""
    with config.open("a") as f:
        f.write(f'\n[rs485.samples]\nenabled = true\nline = "own"\nport = "{link}-samples"\n'
                'baudrate = 921600\nrate_hz = 2000.0\n')
    return config

def _group() -> str:
    return unique_multicast_group()


class ServedProcess:
    """A ``bench sim serve`` child on ``link`` (its pty) and ``group`` (its CAN), starting."""

    def __init__(self, link: Path, *extra: str, shipped: bool = False) -> None:
        self.link, self.group = link, _group()
        relaxed = () if shipped else HEARTBEAT
        self.child = Child(
            [sys.executable, "-m", "bench", "sim", "serve", "--json", "--link", str(link),
             "--can-channel", self.group, *relaxed, *extra],
            name="bench sim serve", cwd=REPO, env={**os.environ, "PYTHONUNBUFFERED": "1"})

    def ready(self) -> None:
        """Wait for its --json line (where it serves); fails the test when it exits or says
        nothing within ``START_TIMEOUT_S``, with what it printed."""
        self.child.wait_for_line(lambda line: line.startswith("{"), START_TIMEOUT_S,
                                 "no --json line saying where it serves")


@contextlib.contextmanager
def serve(tmp_path: Path, *extra: str, shipped: bool = False) -> Iterator[tuple[Path, str]]:
    """``bench sim serve`` in another process: (its pty link, its CAN group); its drive's
    heartbeat timeout relaxed unless ``shipped``. A served bench that exits or says nothing
    within ``START_TIMEOUT_S`` fails the test with what it printed."""
    served = ServedProcess(tmp_path / "rs485", *extra, shipped=shipped)
    try:
        served.ready()
        yield served.link, served.group
    finally:
        served.child.stop()


def wait_for_bench_time(out: Path, process: subprocess.Popen[str], bench_s: float) -> None:
    """Until the run writing ``out`` has recorded ``/bench/loop`` at bench time ``bench_s`` (its
    recording read as it is written); AssertionError when it ends first or not within
    ``START_TIMEOUT_S``. Read five times a second: each read parses the file, CPU the run's
    first ticks need on a 2-core machine."""
    deadline = time.monotonic() + START_TIMEOUT_S
    mcap = out / "run.mcap"
    while time.monotonic() < deadline and process.poll() is None:
        if mcap.exists() and mcap.stat().st_size > 0:
            try:
                loop = read_recording(mcap, warn=False)["/bench/loop"]
            except Exception:  # mid-write, or no loop sample yet
                loop = None
            if loop is not None and loop["t_s"].size and loop["t_s"][-1] >= bench_s:
                return
        time.sleep(0.2)
    raise AssertionError(f"the run did not reach {bench_s} s (exit {process.poll()})")
