"""A finished run into an existing SQLite catalogue at ``HEAD`` with the standard library's
``sqlite3``: what ``Catalogue.add`` does there (the same rows, in one ``BEGIN IMMEDIATE``
transaction, the same connection settings), without importing SQLAlchemy, which costs a
``bench run`` more CPU than any other part of its end. A catalogue that is missing, or not at
``HEAD``, or any other database is left to ``Catalogue`` (which creates and migrates)."""

from __future__ import annotations

import sqlite3
from pathlib import Path

from bench.catalogue.entry import Entry, now_ns
from bench.catalogue.locate import HEAD, SQLITE_TIMEOUT_S, CatalogueError
from bench.catalogue.rows import (
    CHECK_COLUMNS,
    METRIC_COLUMNS,
    RUN_COLUMNS,
    check_rows,
    metric_rows,
    run_row,
)


def _insert(table: str, columns: tuple[str, ...]) -> str:
    return (f"INSERT INTO {table} ({', '.join(columns)}) "
            f"VALUES ({', '.join(':' + c for c in columns)})")


_INSERT_RUN = _insert("runs", RUN_COLUMNS)
_INSERT_CHECK = _insert("checks", CHECK_COLUMNS)
_INSERT_METRIC = _insert("metrics", METRIC_COLUMNS)


def add_to_existing(path: Path, entry: Entry, url: str, source: str) -> bool:
    """Add ``entry`` to the SQLite catalogue ``path`` (replacing the run of its id) when the
    file exists with its schema at ``HEAD``; False (nothing written) otherwise. A database
    error is a ``CatalogueError`` naming ``source`` and ``url``, as ``Catalogue`` says it."""
    if not path.is_file():
        return False
    try:
        connection = sqlite3.connect(path, timeout=SQLITE_TIMEOUT_S, isolation_level=None)
    except sqlite3.Error as exc:
        raise _error(exc, url, source) from None
    try:
        connection.execute("PRAGMA journal_mode=WAL")
        connection.execute(f"PRAGMA busy_timeout={int(SQLITE_TIMEOUT_S * 1000)}")
        connection.execute("PRAGMA foreign_keys=ON")
        if _revision(connection) != HEAD:
            return False
        connection.execute("BEGIN IMMEDIATE")
        try:
            for table, key in (("checks", "run_id"), ("metrics", "run_id"), ("runs", "id")):
                connection.execute(f"DELETE FROM {table} WHERE {key} = ?", (entry.id,))
            connection.execute(_INSERT_RUN, run_row(entry, now_ns()))
            connection.executemany(_INSERT_CHECK, check_rows([entry]))
            connection.executemany(_INSERT_METRIC, metric_rows([entry]))
        except BaseException:
            connection.execute("ROLLBACK")
            raise
        connection.execute("COMMIT")
        return True
    except sqlite3.Error as exc:
        raise _error(exc, url, source) from None
    finally:
        connection.close()


def _revision(connection: sqlite3.Connection) -> str | None:
    found = connection.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND "
                               "name = 'alembic_version'").fetchone()
    if found is None:
        return None
    row = connection.execute("SELECT version_num FROM alembic_version").fetchone()
    return None if row is None or row[0] is None else str(row[0])


def _error(exc: sqlite3.Error, url: str, source: str) -> CatalogueError:
    lines = str(exc).strip().splitlines()
    return CatalogueError(f"{source}: {url}: {lines[0] if lines else type(exc).__name__}")
