"""A finished run into its catalogue: the one place ``bench run`` writes to it. A catalogue that
cannot be written does not fail the run: ``summary.json`` says so (``catalogue_error``) and
``bench runs scan`` indexes the run later."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

from bench.jsonable import write_json


def catalogue_run(run_dir: Path, summary: dict[str, Any], run_meta: dict[str, str],
                  config_url: str | None) -> None:
    """Add the run to its catalogue; on failure, note it in ``summary.json`` and warn."""
    from bench.catalogue import CatalogueError, record_run

    try:
        summary["catalogue"] = record_run(run_dir, summary, run_meta, config_url)
    except CatalogueError as exc:
        summary["catalogue_error"] = str(exc)
        warnings.warn(f"the run was not catalogued: {exc}", stacklevel=2)
    write_json(run_dir / "summary.json", summary)
