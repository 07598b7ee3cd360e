"""A run as one self-contained HTML page: metadata and traceability, acceptance checks, the
figures inline (PNG as data: URIs), the events and the bus statistics. No script, no request to
anything outside the page."""

from __future__ import annotations

import base64
import html
import io
import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from bench.catalogue.figures import speed_torque
from bench.report.source import ReportSource

STYLE = """
body { font-family: sans-serif; margin: 2em auto; max-width: 1200px; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; font-size: 0.9em; }
th { background: #f0f0f0; }
.pass { color: #11772d; font-weight: bold; } .fail { color: #b00020; font-weight: bold; }
.status { font-size: 1.3em; }
img { max-width: 100%; border: 1px solid #ddd; }
.warning, .error, .fatal { color: #b00020; }
"""


def report_html(source: ReportSource) -> str:
    """The page's HTML text."""
    summary = source.summary or {}
    trace = summary.get("traceability") or _trace_from(source)
    status = source.status
    title = f"{source.protocol} run {trace.get('run_id') or source.run_dir.name}"
    parts = [f"<h1>{_e(title)}</h1>",
             f'<p class="status">status: <span class="{_css(status)}">{_e(status)}</span>'
             f" ({_e(summary.get('reason') or source.recording.reason)})</p>"]
    parts.append("<h2>Metadata</h2>" + _pairs(_metadata(source, summary, trace)))
    calibrations = trace.get("calibrations") or []
    if calibrations:
        parts.append("<h2>Calibrations</h2>" + _table(
            ("instrument", "certificate", "due", "expired"),
            [(c["instrument"], c["id"], c["due"], "yes" if c["expired"] else "no")
             for c in calibrations]))
    checks = summary.get("acceptance", [])
    parts.append("<h2>Acceptance checks</h2>" + (_table(
        ("check", "result", "value", "range", "unit"),
        [(c["name"], _verdict(c["passed"]), _n(c.get("value")),
          f"[{_n(c.get('low'))}, {_n(c.get('high'))}]", c.get("unit", "")) for c in checks],
        raw_columns=(1,)) if checks else "<p>none (the run did not finish)</p>"))
    if summary.get("safe_sequence"):
        parts.append("<h2>Safe sequence</h2>" + _table(
            ("step", "confirmed", "elapsed (s)", "error"),
            [(s["name"], _verdict(s["confirmed"]), _n(s["elapsed_s"]), s.get("error", ""))
             for s in summary["safe_sequence"]], raw_columns=(1,)))
    parts.append("<h2>Figures</h2>" + _figure(source))
    metrics = summary.get("metrics") or {}
    if metrics:
        from bench.catalogue.entry import flatten_metrics

        parts.append("<h2>Metrics</h2>" + _table(
            ("metric", "value"), sorted((k, _n(v)) for k, v in flatten_metrics(metrics).items())))
    parts.append("<h2>Events</h2>" + _table(
        ("t (s)", "level", "source", "message"),
        [(f"{e.t_s:.3f}", e.level, e.source, e.message) for e in source.recording.events],
        row_class=[e.level for e in source.recording.events]))
    parts.append("<h2>Bus statistics</h2>" + _bus(summary.get("bus") or {}))
    body = "\n".join(parts)
    return (f'<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
            f"<title>{_e(title)}</title>\n<link rel=\"icon\" href=\"data:,\">\n"
            f"<style>{STYLE}</style>\n</head>\n<body>\n{body}\n</body>\n</html>\n")


def write_report(source: ReportSource, path: Path) -> None:
    path.write_text(report_html(source), encoding="utf-8")


def _trace_from(source: ReportSource) -> dict[str, Any]:
    """Traceability read from the recording's ``run`` record (a run with no summary)."""
    meta = source.recording.metadata.get("run", {})
    trace: dict[str, Any] = {k: meta.get(k) for k in (
        "run_id", "dut_serial", "dut_model", "operator", "bench_id", "software_version",
        "config_sha256", "config_git_commit", "config_git_dirty")}
    try:
        trace["calibrations"] = json.loads(meta.get("calibrations", "[]"))
    except ValueError:
        trace["calibrations"] = []
    return trace


def _metadata(source: ReportSource, summary: dict[str, Any],
              trace: dict[str, Any]) -> list[tuple[str, Any]]:
    run = source.recording.run
    dut = f"{trace.get('dut_serial') or '-'} ({trace.get('dut_model') or '-'})"
    rows: list[tuple[str, Any]] = [
        ("protocol", source.protocol),
        ("device under test", dut),
        ("operator", trace.get("operator")),
        ("bench", trace.get("bench_id")),
        ("software version", trace.get("software_version")),
        ("config sha256", trace.get("config_sha256")),
        ("config git commit", trace.get("config_git_commit")),
        ("config git dirty", trace.get("config_git_dirty")),
        ("backend", summary.get("backend")),
        ("clock", run.clock if run else None),
        ("seed", run.seed if run else None),
        ("host", run.host if run else None),
        ("recording", str(source.recording_path)),
        ("duration (s)", _n(summary.get("duration_s", source.recording.end_time_s))),
    ]
    return rows


def _figure(source: ReportSource) -> str:
    buffer = io.BytesIO()
    speed_torque([(source.protocol, source.recording_path)], buffer,
                 title=f"{source.protocol}: speed and torque (sensor)")
    data = base64.b64encode(buffer.getvalue()).decode()
    return (f'<figure><img id="speed-torque" alt="speed and torque over bench time" '
            f'src="data:image/png;base64,{data}"><figcaption>Speed and torque from the sensor '
            f"(/bench/sensor) and the load reference</figcaption></figure>")


def _bus(bus: dict[str, dict[str, Any]]) -> str:
    if not bus:
        return "<p>none recorded</p>"
    keys = sorted({k for counters in bus.values() for k in counters})
    return _table(("device", *keys), [(device, *(_n(c.get(k)) for k in keys))
                                      for device, c in sorted(bus.items())])


def _pairs(rows: Iterable[tuple[str, Any]]) -> str:
    return _table(("field", "value"), [(k, "-" if v is None else v) for k, v in rows])


def _table(header: Sequence[str], rows: Iterable[Sequence[Any]], raw_columns: Sequence[int] = (),
           row_class: Sequence[str] | None = None) -> str:
    head = "".join(f"<th>{_e(h)}</th>" for h in header)
    lines = []
    for i, row in enumerate(rows):
        cells = "".join(f"<td>{v if j in raw_columns else _e(v)}</td>"
                        for j, v in enumerate(row))
        css = f' class="{_css(row_class[i])}"' if row_class else ""
        lines.append(f"<tr{css}>{cells}</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(lines)}</tbody></table>"


def _verdict(passed: object) -> str:
    return '<span class="pass">PASS</span>' if passed else '<span class="fail">FAIL</span>'


def _n(value: Any) -> str:
    if isinstance(value, float):
        return "-" if not math.isfinite(value) else f"{value:.6g}"
    return "-" if value is None else str(value)


def _e(value: Any) -> str:
    return html.escape(str(value))


def _css(value: str) -> str:
    return "".join(ch for ch in value if ch.isalnum() or ch in "-_")
