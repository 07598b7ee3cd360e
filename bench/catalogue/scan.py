"""``bench runs scan DIR``: index the recordings under a directory, finished or not.

A run directory's ``run.mcap`` with its ``summary.json`` is indexed as the run ended; a
recording whose writer never finished (killed, power lost: no ``summary.json``, no status
record) is indexed as ``interrupted`` with what its readable part says. A study's
``study.json`` is indexed as kind ``study``.
"""

from __future__ import annotations

import contextlib
import json
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from mcap.reader import make_reader

from bench.catalogue.entry import INTERRUPTED, Entry, fallback_id, flatten_metrics, from_run
from bench.errors import BenchError, InputFileError
from bench.recording.run_info import INCOMPLETE, RUN_RECORD, STATUS_RECORD

RECORDING = "run.mcap"


@dataclass
class ScanResult:
    entries: list[Entry] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)  # "path: why", one per file not indexed


def scan(directory: Path) -> ScanResult:
    """The catalogue entries of every run and study under ``directory``."""
    if not directory.is_dir():
        raise InputFileError(directory, "not a directory")
    result = ScanResult()
    for path in sorted(_files(directory)):
        try:
            entry = study_entry(path) if path.name == "study.json" else recording_entry(path)
        except (BenchError, OSError, ValueError, KeyError) as exc:
            result.skipped.append(f"{path}: {exc}")
            continue
        result.entries.append(entry)
    return result


def _files(directory: Path) -> Iterator[Path]:
    yield from directory.rglob(RECORDING)
    yield from directory.rglob("study.json")


def recording_entry(recording: Path) -> Entry:
    """The entry of one recording (and its ``summary.json`` when the run finished)."""
    run_meta, status = _metadata(recording)
    summary_path = recording.parent / "summary.json"
    summary: dict[str, Any] | None = None
    if summary_path.exists():
        try:
            summary = json.loads(summary_path.read_text())
        except ValueError as exc:
            raise InputFileError(summary_path, f"not JSON ({exc})") from None
    if summary is not None and status.get("status", INCOMPLETE) != INCOMPLETE:
        return from_run(run_meta, summary, recording)
    reason = "the recording was not finished (its writer was stopped)"
    entry = from_run(run_meta, None, recording, status=INTERRUPTED, reason=reason)
    entry.duration_s = _readable_seconds(recording)
    return entry


def _metadata(recording: Path) -> tuple[dict[str, str], dict[str, str]]:
    """The ``run`` and ``status`` records: from the summary section of a finished file, else by
    reading what was flushed (the project's own reader recovers a killed file)."""
    try:
        with recording.open("rb") as stream:
            reader = make_reader(stream)
            found = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        if RUN_RECORD in found and STATUS_RECORD in found:
            return found[RUN_RECORD], found[STATUS_RECORD]
    except Exception:
        pass
    from bench.recording.reader import read_recording

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        read = read_recording(recording, warn=False)
    return read.metadata.get(RUN_RECORD, {}), read.metadata.get(STATUS_RECORD, {})


def _readable_seconds(recording: Path) -> float:
    from bench.recording.reader import read_recording

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_recording(recording, warn=False).end_time_s


def study_entry(path: Path) -> Entry:
    """A study's entry from its ``study.json`` (``bench study``): protocol ``study:<name>``,
    status ``success`` when complete, else ``interrupted``; its task counts as metrics."""
    study = json.loads(path.read_text())
    if not isinstance(study, dict) or not isinstance(study.get("study"), dict):
        raise InputFileError(path, "not a study.json of bench study")
    name = str(study["study"].get("name") or path.parent.name)
    started = path.stat().st_mtime_ns
    with contextlib.suppress(KeyError, ValueError):
        written = datetime.strptime(study["written"], "%Y-%m-%dT%H:%M:%SZ")
        started = int(written.replace(tzinfo=UTC).timestamp() * 1e9)
    counts = study.get("counts") or {}
    return Entry(id=fallback_id(path), kind="study", protocol=f"study:{name}",
                 status="success" if study.get("status") == "complete" else INTERRUPTED,
                 reason=str(study.get("status", "")), start_time_ns=started,
                 run_dir=str(path.parent.resolve()), recording="",
                 summary_path=str(path.resolve()), wall_s=study.get("wall_s"),
                 software_version=str(study.get("version", "")),
                 config_sha256=str(study.get("digest", "")),
                 record=study, metrics=flatten_metrics(counts, "counts."))
