"""``bench runs compare``: the headline metrics of several runs side by side."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

TRACE_ROWS = ("protocol", "status", "dut_serial", "operator", "bench_id", "start_time_ns")


def side_by_side(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """``{"runs": [ids], "fields": {name: [value per run]}, "metrics": {name: [...]}}`` over
    every metric any of the runs has (None where a run lacks it)."""
    names = sorted({name for r in records for name in r["metrics"]})
    return {
        "runs": [r["id"] for r in records],
        "fields": {name: [r.get(name) for r in records] for name in TRACE_ROWS},
        "metrics": {name: [r["metrics"].get(name) for r in records] for name in names},
    }
