"""The rows an ``Entry`` makes in the catalogue's tables (``bench.catalogue.schema``), in the
tables' column order, for both writers: ``store`` (SQLAlchemy) and ``sqlite_add`` (``sqlite3``).
A test checks these columns against the tables."""

from __future__ import annotations

import json
from typing import Any

from bench.catalogue.entry import Entry

RUN_COLUMNS = (
    "id", "kind", "protocol", "status", "reason", "start_time_ns", "duration_s", "wall_s",
    "dut_serial", "dut_model", "operator", "bench_id", "backend", "host", "software_version",
    "config_sha256", "config_git_commit", "config_git_dirty", "seed", "clock", "run_dir",
    "recording", "summary_path", "calibrations", "record", "indexed_at_ns",
)
CHECK_COLUMNS = ("run_id", "name", "passed", "value", "low", "high", "unit")  # id: the server's
METRIC_COLUMNS = ("run_id", "name", "value")


def run_row(entry: Entry, indexed_ns: int) -> dict[str, Any]:
    """The ``runs`` row of ``entry``, indexed at ``indexed_ns``."""
    row = {name: getattr(entry, name) for name in RUN_COLUMNS
           if name not in ("calibrations", "record", "indexed_at_ns")}
    row["calibrations"] = json.dumps(entry.calibrations)
    from bench.jsonable import jsonable  # numpy: only for writing

    row["record"] = json.dumps(jsonable(entry.record), default=str)
    row["indexed_at_ns"] = indexed_ns
    return row


def check_rows(entries: list[Entry]) -> list[dict[str, Any]]:
    """The ``checks`` rows of ``entries``."""
    return [{"run_id": e.id, **vars(c)} for e in entries for c in e.checks]


def metric_rows(entries: list[Entry]) -> list[dict[str, Any]]:
    """The ``metrics`` rows of ``entries``."""
    return [{"run_id": e.id, "name": k, "value": v} for e in entries for k, v in e.metrics.items()]
