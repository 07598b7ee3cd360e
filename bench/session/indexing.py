"""A finished run into its catalogue: the one place ``bench run`` writes to it. A catalogue that
cannot be written does not fail the run: ``summary.json`` says so (``catalogue_error``) and
``bench runs scan`` indexes the run later."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from bench.session.files import write_summary


def catalogue_run(run_dir: Path, summary: dict[str, Any], run_meta: dict[str, str],
                  config_url: str | None,
                  write: Callable[[Path, Any], str | None] = write_summary) -> str | None:
    """Add the run to its catalogue; on failure, note it in ``summary.json``. Returns
    why ``summary.json`` could not be written again (``write``: atomic), or None."""
    from bench.catalogue import CatalogueError, record_run

    try:
        summary["catalogue"] = record_run(run_dir, summary, run_meta, config_url)
    except CatalogueError as exc:  # the console's one line comes from this key (bench run)
        summary["catalogue_error"] = str(exc)
    return write(run_dir / "summary.json", summary)
