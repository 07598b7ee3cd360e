"""``bench fit`` end to end: identify, fit the ripple causes through the model, validate."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench.fit.identify import FitResult, _config, identify
from bench.fit.model import CAUSE_KEYS, fit_ripple_causes, validate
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
    step_load = result.recordings.get("step-load")
    if step_load is not None and "motor" in tables:
        protocol = _config(read_recording(Path(step_load), warn=False)).get("protocol", {})
        run = fit_ripple_causes(result, tables, protocol)
        identified = [k for k in identified if not k.startswith("ripple.")]
        identified += [f"ripple.{key}" for key in CAUSE_KEYS.values()]
        validate(result, run, step_load)
    return Fitted(result, tables, identified)
