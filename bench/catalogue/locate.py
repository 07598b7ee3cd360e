"""Where a catalogue is and what its failures say, without SQLAlchemy: the URL a run's catalogue
has (``resolve_url``), the schema revision it must be at (``HEAD``) and ``CatalogueError``.
``bench.catalogue.store`` (SQLAlchemy) and ``bench.catalogue.sqlite_add`` (the standard
library's ``sqlite3``) both use them."""

from __future__ import annotations

import os
from pathlib import Path

from bench.errors import BenchError, ExitCode

ENV = "BENCH_CATALOGUE"
FILE_NAME = "catalogue.sqlite"
HEAD = "0001"  # the newest migration (tests check it is the scripts' head)
SQLITE_TIMEOUT_S = 60.0


class CatalogueError(BenchError):
    """The catalogue cannot be opened or read (exit 3), said in one line."""

    exit_code = ExitCode.BAD_INPUT


def resolve_url(given: str | None, config_url: str | None, runs_dir: Path) -> tuple[str, str]:
    """The catalogue's URL and what named it: ``given`` (``--catalogue``), else the environment
    variable ``BENCH_CATALOGUE``, else ``[catalogue] url``, else ``runs_dir/catalogue.sqlite``.
    A value without ``://`` is a SQLite file path."""
    for value, source in ((given, "--catalogue"), (os.environ.get(ENV), ENV),
                          (config_url, "[catalogue] url")):
        if value:
            return as_url(value), source
    return as_url(str(runs_dir / FILE_NAME)), "default"


def as_url(value: str) -> str:
    """``value`` as a database URL: a value without ``://`` is a SQLite file path."""
    return value if "://" in value else f"sqlite:///{Path(value).resolve()}"


def sqlite_file(url: str) -> Path | None:
    """The file of a plain SQLite file URL (``sqlite:///PATH``: no driver, query or escape), else
    None (another database, or a URL only SQLAlchemy should read)."""
    prefix = "sqlite:///"
    if not url.startswith(prefix) or "?" in url or "%" in url or len(url) == len(prefix):
        return None
    return Path(url[len(prefix):])
