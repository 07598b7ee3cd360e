"""The run catalogue: every run findable, traceable and comparable (``docs/catalogue.md``).

``Catalogue(url)`` (``bench.catalogue.store``) is the database; ``record_run`` adds a finished
run (called once, at the end of ``bench run``); ``bench.catalogue.scan`` indexes recordings on
disk; ``export``, ``compare`` and ``report`` work on what it finds.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from bench.catalogue.store import Catalogue, CatalogueError, Query, Where, redacted, resolve_url

__all__ = ["Catalogue", "CatalogueError", "Query", "Where", "record_run", "resolve_url"]


def record_run(run_dir: Path, summary: dict[str, Any], run_meta: dict[str, str],
               config_url: str | None) -> str:
    """Add the finished run in ``run_dir`` to its catalogue (``resolve_url``: the environment,
    ``[catalogue] url``, else ``catalogue.sqlite`` beside ``run_dir``); returns where."""
    from bench.catalogue.entry import from_run

    url, source = resolve_url(None, config_url, run_dir.resolve().parent)
    with Catalogue(url, source=source) as catalogue:
        catalogue.add(from_run(run_meta, summary, run_dir / "run.mcap"))
    return redacted(url)
