"""The run catalogue: every run findable, traceable and comparable (``docs/catalogue.md``).

``Catalogue(url)`` (``bench.catalogue.store``) is the database; ``record_run`` adds a finished
run (called once, at the end of ``bench run``); ``bench.catalogue.scan`` indexes recordings on
disk; ``export``, ``compare`` and ``report`` work on what it finds. ``store`` (SQLAlchemy) is
imported when one of its names is first used: a run added to an existing SQLite catalogue goes
through ``bench.catalogue.sqlite_add`` and never needs it.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from bench.catalogue.locate import CatalogueError, resolve_url

if TYPE_CHECKING:
    from bench.catalogue.store import Catalogue, Query, Where, redacted

__all__ = ["Catalogue", "CatalogueError", "Query", "Where", "record_run", "redacted",
           "resolve_url"]

_FROM_STORE = ("Catalogue", "Query", "Where", "redacted")


def __getattr__(name: str) -> Any:
    if name in _FROM_STORE:
        from bench.catalogue import store

        return getattr(store, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def record_run(run_dir: Path, summary: dict[str, Any], run_meta: dict[str, str],
               config_url: str | None) -> str:
    """Add the finished run in ``run_dir`` to its catalogue (``resolve_url``: the environment,
    ``[catalogue] url``, else ``catalogue.sqlite`` beside ``run_dir``); returns where."""
    from bench.catalogue.entry import from_run
    from bench.catalogue.locate import sqlite_file
    from bench.catalogue.sqlite_add import add_to_existing

    url, source = resolve_url(None, config_url, run_dir.resolve().parent)
    entry = from_run(run_meta, summary, run_dir / "run.mcap")
    path = sqlite_file(url)
    if path is not None and add_to_existing(path, entry, url, source):
        return url  # a SQLite file's URL has no password to hide
    from bench.catalogue.store import Catalogue, redacted

    with Catalogue(url, source=source) as catalogue:
        catalogue.add(entry)
    return redacted(url)
