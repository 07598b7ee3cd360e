"""What a report is made of: a run directory's ``summary.json`` and its recording, read once."""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench.errors import InputFileError
from bench.recording.reader import Recording, read_recording


@dataclass
class ReportSource:
    run_dir: Path
    recording_path: Path
    recording: Recording
    summary: dict[str, Any] | None  # None: the run never finished

    @property
    def status(self) -> str:
        if self.summary is not None:
            return str(self.summary.get("status", ""))
        return "interrupted" if self.recording.status == "incomplete" else self.recording.status

    @property
    def protocol(self) -> str:
        if self.summary is not None:
            return str(self.summary.get("protocol", ""))
        return self.recording.run.protocol if self.recording.run else ""


def load(run: Path) -> ReportSource:
    """A run given as its directory or its ``run.mcap``; ``InputFileError`` (exit 3) if it has
    no readable recording or a broken ``summary.json``."""
    recording_path = run if run.suffix == ".mcap" else run / "run.mcap"
    if not recording_path.exists():
        raise InputFileError(run, "no run here (neither a run directory with a run.mcap nor a "
                             ".mcap file)")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        recording = read_recording(recording_path, warn=False)
    summary_path = recording_path.parent / "summary.json"
    summary = None
    if summary_path.exists():
        try:
            summary = json.loads(summary_path.read_text())
        except ValueError as exc:
            raise InputFileError(summary_path, f"not JSON ({exc})") from None
        if not isinstance(summary, dict):
            raise InputFileError(summary_path, "not a summary object")
    return ReportSource(recording_path.parent, recording_path, recording, summary)
