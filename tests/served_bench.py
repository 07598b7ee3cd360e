"""``bench sim serve`` in another process and the example hardware config pointed at it: the
hardware backend's counterpart for tests and benchmarks (nothing simulated in the run's own
process)."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from pathlib import Path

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


def hardware_config(tmp_path: Path, port: Path, group: str, *, shipped: bool = False) -> Path:
    """The example hardware config on the served pty and multicast group; its limits relaxed
    for this VM's host stalls unless ``shipped``."""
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
    for old, new in replacements.items():
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = tmp_path / "hardware.toml"
    path.write_text(text)
    return path


def _group() -> str:
    return unique_multicast_group()


@contextlib.contextmanager
def serve(tmp_path: Path, *extra: str, shipped: bool = False) -> Iterator[tuple[Path, str]]:
    """``bench sim serve`` in another process: (its pty link, its CAN group); its drive's
    heartbeat timeout relaxed unless ``shipped``. A served bench that exits or says nothing
    within ``START_TIMEOUT_S`` fails the test with what it printed."""
    group = _group()
    link = tmp_path / "rs485"
    relaxed = () if shipped else HEARTBEAT
    child = Child([sys.executable, "-m", "bench", "sim", "serve", "--json", "--link", str(link),
                   "--can-channel", group, *relaxed, *extra],
                  name="bench sim serve", cwd=REPO, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        # --json: where it serves, on one line
        child.wait_for_line(lambda line: line.startswith("{"), START_TIMEOUT_S,
                            "no --json line saying where it serves")
        yield link, group
    finally:
        child.stop()
