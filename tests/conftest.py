"""Shared fixtures: run the ``bench`` CLI in-process and capture its output and exit code; a
udp_multicast group of its own for every test that opens one. The ``realtime`` mark on the
modules whose outcome depends on the wall clock (``make test`` runs them alone, after the rest has
run on two workers)."""

from __future__ import annotations

import ipaddress
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

from bench.cli import main

REPO = Path(__file__).resolve().parents[1]

# Modules that time the wall clock: real-time runs, served benches, signals at a moment, wire
# timing, live viewers. ``make test`` runs them by themselves (``-m realtime``), after the rest
# (``-m "not realtime"`` on two xdist workers), so a CPU-bound test never shares the machine
# with them.
REALTIME_MODULES = frozenset({
    "tests/bench/test_cli_sim_serve.py",
    "tests/bench/test_cli_view.py",
    "tests/bench/test_clocks.py",
    "tests/bench/test_instruments_own_line.py",
    "tests/bench/test_run_hardware.py",
    "tests/bench/test_run_hardware_faults.py",
    "tests/bench/test_run_hardware_stall.py",
    "tests/bench/test_run_realtime_overruns.py",
    "tests/bench/test_run_served_child.py",
    "tests/bench/test_run_signals.py",
    "tests/bench/test_sensor_samples.py",
    "tests/bench/test_storage_faults.py",
    "tests/bench/test_viewer_live.py",
    "tests/commissioning/test_doctor.py",
    "tests/commissioning/test_sim_serve_profiles.py",
    "tests/drivers/test_wire_timing.py",
    "tests/sim/test_emulator_line.py",
    "tests/sim/test_realtime_world_wakeups.py",
})


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if item.path.relative_to(REPO).as_posix() in REALTIME_MODULES:
            item.add_marker(pytest.mark.realtime)


@dataclass
class CliResult:
    exit_code: int
    stdout: str
    stderr: str


@pytest.fixture
def run_cli(capsys: pytest.CaptureFixture[str]) -> Callable[..., CliResult]:
    """Call ``bench`` with arguments, in-process; returns exit code, stdout and stderr."""

    def _run(*args: str) -> CliResult:
        capsys.readouterr()
        code = main(list(args))
        out, err = capsys.readouterr()
        return CliResult(code, out, err)

    return _run


@pytest.fixture
def repo() -> Path:
    return REPO


def unique_multicast_group(ipv6: bool = False) -> str:
    """A udp_multicast group that no other test, test run or served bench on this host picks:
    random bits from the OS (a seeded ``random`` would repeat across runs), never python-can's
    default groups. IPv4 in 239.128.0.0/9 (administratively scoped), IPv6 in ff15::/16."""
    bits = int.from_bytes(os.urandom(8), "big")
    if ipv6:
        return str(ipaddress.IPv6Address((0xFF15 << 112) | (0x1BE7C4 << 64) | bits))
    return str(ipaddress.IPv4Address((239 << 24) | (1 << 23) | (bits & 0x7FFFFF)))


@pytest.fixture
def multicast_group() -> Callable[..., str]:
    """``multicast_group()`` (or ``multicast_group(ipv6=True)``): a new unique group per call."""
    return unique_multicast_group
