"""The study directory: finished rows in Parquet, resumable, and ``study.json``.

``--out DIR`` holds ``study.json`` (the study, the package version, counts, wall time),
``results.parquet`` (one row per point and seed) and ``parts/`` (the rows as they arrive, one
Parquet file per flush, so an interrupted study loses nothing it received). A row is keyed by
its task key (resolved configuration, seed, package version): on a second run only tasks whose
key has no row are computed. A directory holding a different study is refused (exit 3).

A part file that cannot be written (a full disk) leaves no partial file behind and raises
``ResultsCannotGrow``: the study stops, every row written before is intact, and running the same
command again once there is room computes only the missing rows (none lost, none doubled).
"""

from __future__ import annotations

import contextlib
import json
import math
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from bench.errors import ConfigError
from bench.recording.durable_file import storage_fault_text
from bench.study.metrics import metric_names
from bench.study.plan import Plan
from bench.study.points import Row

STUDY_JSON = "study.json"
RESULTS = "results.parquet"
PARTS = "parts"
FIXED = ("point", "seed", "key")
TRAILING = ("wall_s", "worker", "error")


class ResultsCannotGrow(Exception):
    """A part file could not be written (the storage fault in one line); the rows not written
    stay in ``Store.pending``."""

    def __init__(self, fault: str) -> None:
        self.fault = fault
        super().__init__(fault)


def _axis_type(values: list[Any]) -> pa.DataType:
    if all(isinstance(v, bool) for v in values):
        return pa.bool_()
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return pa.int64()
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return pa.float64()
    return pa.string()


def results_schema(plan: Plan) -> pa.Schema:
    """Columns: point, seed, key, every axis, every metric, wall_s, worker, error."""
    fields = [pa.field("point", pa.int64()), pa.field("seed", pa.int64()),
              pa.field("key", pa.string())]
    for axis in plan.axes:
        fields.append(pa.field(axis, _axis_type([p[axis] for p in plan.points])))
    fields += [pa.field(m, pa.float64()) for m in metric_names(plan.study.run)]
    fields += [pa.field("wall_s", pa.float64()), pa.field("worker", pa.string()),
               pa.field("error", pa.string())]
    return pa.schema(fields)


def record(plan: Plan, row: Row) -> dict[str, Any]:
    """A worker's row as one flat record of :func:`results_schema`."""
    point = plan.points[row["point"]]
    metrics = row["metrics"]
    flat: dict[str, Any] = {"point": row["point"], "seed": row["seed"], "key": row["key"]}
    for axis in plan.axes:
        value = point[axis]
        flat[axis] = value if not isinstance(value, float) or math.isfinite(value) else None
    for name in metric_names(plan.study.run):
        flat[name] = metrics.get(name, math.nan)
    flat.update(wall_s=row["wall_s"], worker=row["worker"], error=row["error"])
    return flat


class Store:
    """Finished rows of one study directory (existing ones read at open)."""

    def __init__(self, out: Path, plan: Plan) -> None:
        self.out, self.plan = out, plan
        self.schema = results_schema(plan)
        self.rows: dict[str, dict[str, Any]] = {}
        self.pending: list[dict[str, Any]] = []
        self._part = 0
        self._load()

    @property
    def parts_dir(self) -> Path:
        return self.out / PARTS

    def _load(self) -> None:
        wanted = {t.key for t in self.plan.tasks}
        files = sorted(self.parts_dir.glob("part-*.parquet")) if self.parts_dir.is_dir() else []
        results = self.out / RESULTS
        for path in ([results] if results.is_file() else []) + files:
            for rec in pq.read_table(path).to_pylist():
                if rec.get("key") in wanted:
                    self.rows[rec["key"]] = rec
        self._part = max((int(f.stem.split("-")[1]) for f in files), default=0)

    def done(self, retry_failed: bool = False) -> set[str]:
        """Keys with a row (failed ones too, unless ``retry_failed``)."""
        return {k for k, r in self.rows.items() if not (retry_failed and r.get("error"))}

    def add(self, row: Row) -> dict[str, Any]:
        rec = record(self.plan, row)
        self.rows[rec["key"]] = rec
        self.pending.append(rec)
        return rec

    def flush(self) -> None:
        """Write the rows received since the last flush as one more part file."""
        if not self.pending:
            return
        self.parts_dir.mkdir(parents=True, exist_ok=True)
        self._part += 1
        path = self.parts_dir / f"part-{self._part:06d}.parquet"
        tmp = path.with_suffix(".tmp")
        try:
            pq.write_table(pa.Table.from_pylist(self.pending, schema=self.schema), tmp)
            tmp.replace(path)
        except OSError as exc:  # a full disk: no partial part, the rows stay pending
            with contextlib.suppress(OSError):
                tmp.unlink()
            self._part -= 1
            raise ResultsCannotGrow(storage_fault_text(exc, path)) from None
        self.pending = []

    @property
    def written(self) -> int:
        """Rows on disk (read at open or flushed since)."""
        return len(self.rows) - len(self.pending)

    def table(self) -> pa.Table:
        """Every row of the plan that is done, in point then seed order."""
        order = {t.key: i for i, t in enumerate(self.plan.tasks)}
        recs = sorted((r for k, r in self.rows.items() if k in order),
                      key=lambda r: order[r["key"]])
        return pa.Table.from_pylist(recs, schema=self.schema)

    def consolidate(self) -> Path:
        """Write ``results.parquet`` (all rows) and drop the part files it now holds."""
        self.flush()
        path = self.out / RESULTS
        tmp = path.with_suffix(".tmp")
        pq.write_table(self.table(), tmp)
        tmp.replace(path)
        for part in self.parts_dir.glob("part-*.parquet") if self.parts_dir.is_dir() else ():
            part.unlink()
        return path


def prepare_out(out: Path, plan: Plan) -> dict[str, Any] | None:
    """Create ``out`` or check that it holds this study; returns its previous study.json."""
    source = f"--out {out}"
    if out.exists() and not out.is_dir():
        raise ConfigError(source, None, "is a file, not a directory")
    previous = None
    marker = out / STUDY_JSON
    if marker.is_file():
        try:
            previous = json.loads(marker.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise ConfigError(source, None, f"{STUDY_JSON} is not readable JSON") from None
        if previous.get("digest") != plan.study.digest():
            name = previous.get("study", {}).get("name", "?")
            raise ConfigError(source, None, f"holds results of a different study ({name!r}, "
                              f"from {previous.get('study_file', '?')}); choose another directory")
    elif out.is_dir() and any(out.iterdir()):
        raise ConfigError(source, None, f"exists and is not a study directory (no {STUDY_JSON}); "
                          "choose another directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(source, None, f"cannot create: {exc.strerror}") from None
    return previous


def write_study_json(out: Path, plan: Plan, info: dict[str, Any]) -> Path:
    """``study.json``: the study, its digest, the package version and ``info`` (counts, ...)."""
    path = out / STUDY_JSON
    data = {"study": plan.study.canonical(), "study_file": plan.study.source,
            "config_files": plan.study.config_names(),
            "digest": plan.study.digest(), "version": plan.version,
            "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), **info}
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(_jsonable(data), indent=2) + "\n")
    tmp.replace(path)
    return path


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def counts(rows: Iterable[dict[str, Any]], plan: Plan) -> dict[str, int]:
    recs = list(rows)
    failed = sum(1 for r in recs if r.get("error"))
    return {"points": len(plan.points), "seeds": plan.study.section.seeds,
            "tasks": len(plan.tasks), "done": len(recs), "failed": failed,
            "missing": len(plan.tasks) - len(recs)}
