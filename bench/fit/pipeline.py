"""``bench fit`` end to end: identify, fit the ripple causes through the model, validate."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench.fit.identify import FitResult, identify
from bench.fit.model import CAUSE_KEYS, fit_ripple_causes, run_protocol, validate
from bench.fit.preset import fitted_preset, fitted_tables
from bench.recording import read_recording


@dataclass
class Fitted:
    """The estimates, the preset's tables and text."""

    result: FitResult
    tables: dict[str, Any]
    identified: list[str]

    @property
    def preset(self) -> str:
        return fitted_preset(self.result, self.tables, self.identified)


def fit(paths: list[Path]) -> Fitted:
    """Every step of ``bench fit`` on the recordings (``InputFileError`` for a bad one)."""
    result = identify(paths)
    tables, identified = fitted_tables(result)
    runs = {name: read_recording(Path(path), warn=False)
            for name, path in result.recordings.items()}
    if "step-load" in runs:
        run = fit_ripple_causes(result, tables, runs["step-load"])
        identified = [k for k in identified if not k.startswith("ripple.")]
        identified += [f"ripple.{key}" for key in CAUSE_KEYS.values()]
        validate(result, "step-load", runs["step-load"], run)
    for name, recording in runs.items():
        if name != "step-load":
            validate(result, name, recording, run_protocol(tables, recording))
    return Fitted(result, tables, identified)
