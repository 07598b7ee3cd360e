"""One catalogue entry, built from what a run leaves: its ``summary.json`` and the ``run`` record
of its recording, or the recording alone when the run was killed (status ``interrupted``)."""

from __future__ import annotations

import json
import math
import socket
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

INTERRUPTED = "interrupted"  # the writer never finished (killed, power lost)
KINDS = ("run", "paper", "study")


@dataclass
class CheckRow:
    name: str
    passed: bool
    value: float | None
    low: float | None
    high: float | None
    unit: str


@dataclass
class Entry:
    """A run as the catalogue holds it (the columns of ``runs``, its checks and metrics)."""

    id: str
    protocol: str
    status: str
    start_time_ns: int
    run_dir: str
    recording: str
    kind: str = "run"
    reason: str = ""
    duration_s: float | None = None
    wall_s: float | None = None
    dut_serial: str | None = None
    dut_model: str = ""
    operator: str = ""
    bench_id: str = ""
    backend: str = ""
    host: str = ""
    software_version: str = ""
    config_sha256: str = ""
    config_git_commit: str | None = None
    config_git_dirty: bool | None = None
    seed: int | None = None
    clock: str = ""
    summary_path: str | None = None
    calibrations: list[dict[str, Any]] = field(default_factory=list)
    record: dict[str, Any] = field(default_factory=dict)
    checks: list[CheckRow] = field(default_factory=list)
    metrics: dict[str, float | None] = field(default_factory=dict)


def flatten_metrics(metrics: Any, prefix: str = "") -> dict[str, float | None]:
    """Numeric leaves of a metrics tree as ``a.b.c -> value`` (lists by index, NaN as None)."""
    out: dict[str, float | None] = {}
    items = (metrics.items() if isinstance(metrics, dict)
             else enumerate(metrics) if isinstance(metrics, list) else ())
    for key, value in items:
        name = f"{prefix}{key}"
        if isinstance(value, bool):
            out[name] = float(value)
        elif isinstance(value, int | float):
            out[name] = float(value) if math.isfinite(value) else None
        elif value is None:
            out[name] = None
        elif isinstance(value, dict | list):
            out.update(flatten_metrics(value, f"{name}."))
    return out


def fallback_id(recording: Path, host: str | None = None) -> str:
    """The id of a recording that names none (made before run ids): the same on every scan."""
    where = f"{host or socket.gethostname()}:{recording.resolve()}"
    return str(uuid.uuid5(uuid.NAMESPACE_URL, where))


def from_run(run_meta: dict[str, str], summary: dict[str, Any] | None, recording: Path,
             status: str | None = None, reason: str = "") -> Entry:
    """An entry from a recording's ``run`` record and (when there is one) its summary."""
    trace = (summary or {}).get("traceability") or {}
    host = run_meta.get("host", "")
    run_id = trace.get("run_id") or run_meta.get("run_id") or fallback_id(recording, host)
    calibrations = trace.get("calibrations")
    if calibrations is None:
        try:
            calibrations = json.loads(run_meta.get("calibrations", "[]"))
        except ValueError:
            calibrations = []
    dirty_text = run_meta.get("config_git_dirty", "")
    start = int(run_meta.get("start_time_ns") or 0) or int(recording.stat().st_mtime_ns)
    summary_path = recording.parent / "summary.json"
    entry = Entry(
        id=run_id,
        protocol=(summary or {}).get("protocol") or run_meta.get("protocol", ""),
        status=status or (summary or {}).get("status", INTERRUPTED),
        reason=reason or (summary or {}).get("reason", ""),
        start_time_ns=start,
        run_dir=str(recording.parent.resolve()),
        recording=str(recording.resolve()),
        duration_s=(summary or {}).get("duration_s"),
        wall_s=(summary or {}).get("wall_s"),
        dut_serial=trace.get("dut_serial", run_meta.get("dut_serial") or None),
        dut_model=trace.get("dut_model", run_meta.get("dut_model", "")),
        operator=trace.get("operator", run_meta.get("operator", "")),
        bench_id=trace.get("bench_id", run_meta.get("bench_id", "")),
        backend=(summary or {}).get("backend") or run_meta.get("backend", ""),
        host=host,
        software_version=trace.get("software_version", run_meta.get("software_version", "")),
        config_sha256=trace.get("config_sha256", run_meta.get("config_sha256", "")),
        config_git_commit=trace.get("config_git_commit", run_meta.get("config_git_commit")
                                    or None),
        config_git_dirty=trace.get("config_git_dirty",
                                   None if dirty_text == "" else dirty_text == "true"),
        seed=(summary or {}).get("seed", _int(run_meta.get("seed"))),
        clock=(summary or {}).get("clock") or run_meta.get("clock", ""),
        summary_path=str(summary_path.resolve()) if summary is not None else None,
        calibrations=list(calibrations),
        record=summary if summary is not None else {"run": {k: v for k, v in run_meta.items()
                                                            if k != "config_toml"}},
    )
    if summary is not None:
        entry.metrics = flatten_metrics(summary.get("metrics", {}))
        entry.checks = [CheckRow(c["name"], bool(c["passed"]), _num(c.get("value")),
                                 _num(c.get("low")), _num(c.get("high")), c.get("unit", ""))
                        for c in summary.get("acceptance", [])]
    return entry


def _num(value: Any) -> float | None:
    return float(value) if isinstance(value, int | float) and math.isfinite(value) else None


def _int(value: str | None) -> int | None:
    try:
        return int(value) if value else None
    except ValueError:
        return None


def now_ns() -> int:
    return time.time_ns()
