"""Real-time runs at the shipped limits on a shared machine: a run the machine starved is tried
again.

At the shipped limits the bench trips a run on a host stall: a tick checked more than
``limits.max_lateness_s`` (0.1 s) after its deadline. A real-time run and its served bench take
about 0.55 of a core between them on this 2-core VM; given 0.6 (measured with a CFS quota) or
paused by the hypervisor for 0.1 s, a run trips so, whatever the code under test does. That trip
is the bench being right, not the subject of the test. :func:`until_not_starved` runs the test's
scenario again (afresh: a new served bench, a new output directory), at most ``ATTEMPTS`` times,
and says so in a warning for each starved attempt; every attempt starved fails the test, and any
other failure fails it at once. A starved run must still have stopped safely.
"""

from __future__ import annotations

import json
import subprocess
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import pytest

from tests.served_bench import wait_for_bench_time

ATTEMPTS = 3
T = TypeVar("T")


class Starved(Exception):
    """A run tripped by a host stall that the test did not cause (the trip's message)."""


class StarvedRunWarning(UserWarning):
    """An attempt of a real-time test was starved by the machine and tried again."""


def raise_if_starved(summary: dict[str, Any]) -> None:
    """Raise :class:`Starved` if the run of ``summary`` was tripped by a host stall, once its
    safe sequence is checked as confirmed (a starved run still stops safely)."""
    trip = summary.get("trip")
    if trip is None or trip.get("cause") != "host_stall":
        return
    steps = summary["safe_sequence"]
    assert [s["name"] for s in steps] == ["release load", "disable drive"], steps
    assert all(s["confirmed"] for s in steps), steps
    raise Starved(trip["message"])


def raise_if_run_starved(out: Path) -> None:
    """:func:`raise_if_starved` for the run that wrote ``out`` (nothing if it left no summary)."""
    summary = out / "summary.json"
    if summary.exists():
        raise_if_starved(json.loads(summary.read_text()))


def wait_for_bench_time_unless_starved(out: Path, run: subprocess.Popen[str],
                                       bench_s: float) -> None:
    """:func:`tests.served_bench.wait_for_bench_time`; a run that ended first (exit 4) because
    of a host stall raises :class:`Starved` instead of its AssertionError."""
    try:
        wait_for_bench_time(out, run, bench_s)
    except AssertionError:
        if run.wait(timeout=60) == 4:
            raise_if_run_starved(out)
        raise


def until_not_starved(scenario: Callable[[int], T]) -> T:
    """``scenario(attempt)`` (attempt 0, 1, ...) until one is not :class:`Starved`; its result."""
    stalls: list[str] = []
    for attempt in range(ATTEMPTS):
        try:
            return scenario(attempt)
        except Starved as starved:
            stalls.append(str(starved))
            warnings.warn(StarvedRunWarning(
                f"attempt {attempt + 1} of {ATTEMPTS} starved by the machine: {starved}"),
                stacklevel=2)
    pytest.fail(f"all {ATTEMPTS} attempts were tripped by host stalls (the machine starved "
                f"them): {stalls}")
