"""``bench runs``: the run catalogue (``docs/catalogue.md``): list, show, compare, export, scan.

The catalogue is ``--catalogue URL|FILE``, else ``$BENCH_CATALOGUE``, else
``runs/catalogue.sqlite``. Exit codes: 0 done, 2 a bad argument (an unknown run id, a bad
``--where`` or ``--since``), 3 a catalogue or recording that cannot be read.
"""

from __future__ import annotations

import json
import re
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import click

from bench.errors import UsageError

# Kept light: ``bench runs list`` imports only click, SQLAlchemy and the catalogue (no config
# models, no numpy); what else a subcommand needs it imports itself.
RUNS_DIR = Path("runs")  # bench.session.files.RUNS_DIR

SINCE_RELATIVE = re.compile(r"^(\d+(?:\.\d+)?)([smhdw])$")
SECONDS = {"s": 1, "m": 60, "h": 3600, "d": 86400, "w": 604800}
OPS = ("<", "<=", ">", ">=", "=", "==", "!=")

catalogue_option = click.option(
    "--catalogue", "catalogue_url", default=None, metavar="URL|FILE",
    help="The catalogue: an SQLAlchemy URL or a SQLite file (default: $BENCH_CATALOGUE, else "
    "runs/catalogue.sqlite).")


def open_catalogue(catalogue_url: str | None, create: bool = False,
                   runs_dir: Path = RUNS_DIR) -> Any:
    """The catalogue named by ``--catalogue``, the environment, else ``runs_dir``'s file."""
    from bench.catalogue import Catalogue, resolve_url

    url, source = resolve_url(catalogue_url, None, runs_dir)
    return Catalogue(url, source=source, create=create)


def parse_since(text: str) -> int:
    """``--since``: an ISO date or time (UTC unless it says), or an age like ``7d``, ``12h``;
    Unix ns."""
    relative = SINCE_RELATIVE.match(text.strip())
    if relative:
        seconds = float(relative.group(1)) * SECONDS[relative.group(2)]
        return time.time_ns() - int(seconds * 1e9)
    try:
        when = datetime.fromisoformat(text.strip())
    except ValueError:
        raise UsageError(f"--since {text!r}: not a date (2026-11-30, 2026-11-30T08:00) or an age "
                         "(30d, 12h, 15m)") from None
    if when.tzinfo is None:
        when = when.replace(tzinfo=UTC)
    return int(when.timestamp() * 1e9)


def parse_where(items: tuple[tuple[str, str, str], ...]) -> list[Any]:
    from bench.catalogue import Where

    wheres = []
    for metric, op, value in items:
        if op not in OPS:
            raise UsageError(f"--where {metric} {op} {value}: the operator must be one of "
                             f"{' '.join(OPS)}")
        try:
            number = float(value)
        except ValueError:
            raise UsageError(f"--where {metric} {op} {value}: {value!r} is not a number") \
                from None
        wheres.append(Where(metric, op, number))
    return wheres


def json_option(func: Any) -> Any:
    """``--json`` (as ``bench.cli.common.json_option``, without its imports)."""
    return click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")(func)


def emit_json(obj: Any) -> None:
    """Print ``obj`` as indented JSON (NaN and inf as null, as every command does)."""
    from bench.session.files import json_text

    click.echo(json_text(obj))


def _console(stderr: bool = False) -> Any:
    from rich.console import Console

    return Console(stderr=stderr, highlight=False)


def _warn(message: str) -> None:
    _console(stderr=True).print(message)


def _when(ns: int) -> str:
    return datetime.fromtimestamp(ns / 1e9, UTC).strftime("%Y-%m-%d %H:%M:%S")


@click.group()
def runs() -> None:
    """The run catalogue: every run, findable by device, protocol, status, bench and time."""


@runs.command(name="list")
@click.option("--dut", default=None, metavar="SERIAL", help="Runs of this device under test.")
@click.option("--protocol", default=None, help="Runs of this protocol (step-load, ...).")
@click.option("--status", default=None,
              type=click.Choice(["success", "fail", "abort", "interrupted"]),
              help="Runs that ended so.")
@click.option("--since", default=None, metavar="WHEN",
              help="Runs started since an ISO date/time (UTC) or an age (30d, 12h).")
@click.option("--bench", "bench_id", default=None, metavar="ID", help="Runs of this bench.")
@click.option("--where", "where", nargs=3, multiple=True, metavar="METRIC OP VALUE",
              help="A headline metric compared with a number, e.g. "
              "--where loaded.torque_ripple_pct '<' 12 (repeatable).")
@click.option("--limit", type=click.IntRange(min=1), default=None, help="At most N runs.")
@catalogue_option
@json_option
def list_runs(dut: str | None, protocol: str | None, status: str | None, since: str | None,
              bench_id: str | None, where: tuple[tuple[str, str, str], ...], limit: int | None,
              catalogue_url: str | None, as_json: bool) -> None:
    """The catalogued runs, newest first."""
    from bench.catalogue import Query

    query = Query(dut=dut, protocol=protocol, status=status, bench=bench_id,
                  since_ns=None if since is None else parse_since(since),
                  where=parse_where(where), limit=limit)
    with open_catalogue(catalogue_url) as catalogue:
        rows = catalogue.find(query)
    if as_json:
        click.echo(json.dumps(rows, indent=2))  # plain values only (NULL for NaN)
        return
    if not rows:
        _console().print("no runs")
        return
    from rich.table import Table

    table = Table(box=None, pad_edge=False)
    for name in ("id", "started (UTC)", "protocol", "status", "DUT", "bench", "operator"):
        table.add_column(name)
    for row in rows:
        table.add_row(row["id"][:8], _when(row["start_time_ns"]), row["protocol"], row["status"],
                      row["dut_serial"] or "-", row["bench_id"], row["operator"])
    _console().print(table)
    _console().print(f"{len(rows)} run(s)")


@runs.command()
@click.argument("run_id")
@catalogue_option
@json_option
def show(run_id: str, catalogue_url: str | None, as_json: bool) -> None:
    """One run's record: traceability, status, checks, metrics, files."""
    with open_catalogue(catalogue_url) as catalogue:
        record = catalogue.get(run_id)
    if as_json:
        emit_json(record)
        return
    for key, value in record.items():
        if key in ("record", "checks", "metrics", "calibrations"):
            continue
        _console().print(f"{key}: {_when(value) if key == 'start_time_ns' else value}")
    for cal in record["calibrations"]:
        mark = " (EXPIRED)" if cal.get("expired") else ""
        _console().print(f"calibration {cal['instrument']}: {cal['id']} due {cal['due']}{mark}")
    for check in record["checks"]:
        verdict = "PASS" if check["passed"] else "FAIL"
        _console().print(f"  {verdict} {check['name']} {check['value']} {check['unit']} in "
                      f"[{check['low']}, {check['high']}]")
    for name, value in record["metrics"].items():
        _console().print(f"  {name} = {value}")


@runs.command()
@click.argument("run_ids", nargs=-1, required=True)
@click.option("--plot", type=click.Path(path_type=Path), default=None,
              help="The overlay figure of speed and torque (default: compare-<ids>.png).")
@catalogue_option
@json_option
def compare(run_ids: tuple[str, ...], plot: Path | None, catalogue_url: str | None,
            as_json: bool) -> None:
    """Metrics of two or more runs side by side, and one overlay figure of speed and torque."""
    from bench.catalogue.compare import side_by_side
    from bench.catalogue.figures import speed_torque

    if len(run_ids) < 2:
        raise UsageError("bench runs compare: give two run ids or more")
    with open_catalogue(catalogue_url) as catalogue:
        records = [catalogue.get(run_id) for run_id in run_ids]
    table = side_by_side(records)
    plot = plot or Path(f"compare-{'-'.join(r['id'][:8] for r in records)}.png")
    recordings = [(r["id"][:8], Path(r["recording"])) for r in records
                  if r["recording"] and Path(r["recording"]).exists()]
    if len(recordings) < len(records):
        missing = [r["id"][:8] for r in records if (r["id"][:8], Path(r["recording"]))
                   not in recordings]
        _warn(f"warning: no recording on disk for {', '.join(missing)}")
    speed_torque(recordings, plot, title="Speed and torque: " + " vs ".join(
        label for label, _ in recordings))
    table["plot"] = str(plot)
    if as_json:
        emit_json(table)
        return
    from rich.table import Table

    out = Table(box=None, pad_edge=False)
    out.add_column("")
    for run_id in table["runs"]:
        out.add_column(run_id[:8])
    for name, values in table["fields"].items():
        out.add_row(name, *(_when(v) if name == "start_time_ns" else str(v) for v in values))
    for name, values in table["metrics"].items():
        out.add_row(name, *("-" if v is None else f"{v:.6g}" for v in values))
    _console().print(out)
    _console().print(f"figure: {plot}")


@runs.command()
@click.argument("run_id")
@click.option("--format", "fmt", type=click.Choice(["csv", "mdf4", "parquet"]), required=True,
              help="mdf4: one file (asammdf); csv, parquet: a directory, one file per topic.")
@click.option("--out", type=click.Path(path_type=Path), required=True,
              help="The MDF4 file, or the directory of the CSV / Parquet files.")
@catalogue_option
def export(run_id: str, fmt: str, out: Path, catalogue_url: str | None) -> None:
    """Every topic of a run with its units, as CSV, MDF4 or Parquet."""
    from bench.catalogue.export import export as write
    from bench.errors import InputFileError

    with open_catalogue(catalogue_url) as catalogue:
        record = catalogue.get(run_id)
    recording = Path(record["recording"])
    if not recording.exists():
        raise InputFileError(recording, "the run's recording is not on disk")
    if fmt != "mdf4" and out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a directory ({fmt} writes one file "
                         "per topic into a directory)")
    files = write(recording, fmt, out)
    _console().print(f"{len(files)} file(s): {out}")


@runs.command()
@click.argument("directory", type=click.Path(path_type=Path))
@catalogue_option
@json_option
def scan(directory: Path, catalogue_url: str | None, as_json: bool) -> None:
    """Index every recording (run.mcap) and study (study.json) under DIRECTORY, finished or
    killed (status interrupted); already catalogued runs are updated. Default catalogue:
    $BENCH_CATALOGUE, else DIRECTORY/catalogue.sqlite."""
    from bench.catalogue.scan import scan as find

    found = find(directory)
    with open_catalogue(catalogue_url, create=True, runs_dir=directory) as catalogue:
        catalogue.add_many(found.entries)
    for line in found.skipped:
        _warn(f"skipped {line}")
    counts: dict[str, int] = {}
    for entry in found.entries:
        counts[entry.status] = counts.get(entry.status, 0) + 1
    if as_json:
        emit_json({"indexed": len(found.entries), "by_status": counts,
                   "ids": [e.id for e in found.entries], "skipped": found.skipped})
        return
    by_status = ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) or "none"
    _console().print(f"indexed {len(found.entries)} run(s) from {directory} ({by_status})")
