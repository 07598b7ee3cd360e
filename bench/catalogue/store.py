"""The catalogue itself: a database behind SQLAlchemy (a SQLite file by default, PostgreSQL by
URL), its schema kept by Alembic, entries added (each in one transaction) and queried.

SQLite is opened in WAL mode with a long busy timeout, so many processes write one file at once;
PostgreSQL takes any number of writers (ids are UUIDs made by the writer). The schema migration
runs under a lock (``BEGIN IMMEDIATE`` on SQLite, an advisory lock on PostgreSQL), so two
processes opening a new catalogue at once both find it created once.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import sqlalchemy as sa
from sqlalchemy import event
from sqlalchemy.engine import Connection, Engine, make_url
from sqlalchemy.exc import ArgumentError, DBAPIError, NoSuchModuleError

from bench.catalogue.entry import Entry, now_ns
from bench.catalogue.locate import (
    ENV,
    FILE_NAME,
    HEAD,
    SQLITE_TIMEOUT_S,
    CatalogueError,
    as_url,
    resolve_url,
)
from bench.catalogue.rows import check_rows, metric_rows, run_row
from bench.catalogue.schema import checks, metadata, metrics, runs
from bench.errors import UsageError

__all__ = ["ENV", "FILE_NAME", "HEAD", "MIGRATIONS", "SQLITE_TIMEOUT_S", "Catalogue",
           "CatalogueError", "Query", "Where", "redacted", "resolve_url"]

MIGRATIONS = Path(__file__).parent / "migrations"
PG_MIGRATION_LOCK = 27_0001  # pg_advisory_xact_lock key of the schema migration
OPS = {"<": "__lt__", "<=": "__le__", ">": "__gt__", ">=": "__ge__", "=": "__eq__",
       "==": "__eq__", "!=": "__ne__"}
LIST_COLUMNS = [c for c in runs.c if c.name != "record"]


@dataclass(frozen=True)
class Where:
    """``--where METRIC OP VALUE``: a headline metric compared with a number."""

    metric: str
    op: str
    value: float


@dataclass
class Query:
    """The filters of ``bench runs list`` (all optional, combined with AND)."""

    dut: str | None = None
    protocol: str | None = None
    status: str | None = None
    bench: str | None = None
    since_ns: int | None = None
    where: list[Where] = field(default_factory=list)
    limit: int | None = None


def redacted(url: str) -> str:
    """``url`` with any password hidden, for messages."""
    try:
        return make_url(url).render_as_string(hide_password=True)
    except ArgumentError:
        return url


class Catalogue:
    """An open catalogue. ``create``: make the database (a SQLite file) and its schema when
    missing; otherwise a missing SQLite file is a ``CatalogueError``."""

    def __init__(self, url: str, *, source: str = "--catalogue", create: bool = True) -> None:
        url = as_url(url)
        self.url = url
        self.source = source
        try:
            parsed = make_url(url)
        except (ArgumentError, ValueError):
            raise CatalogueError(f"{source}: {url!r} is not a database URL "
                                 "(postgresql+psycopg://... or a SQLite file)") from None
        if parsed.drivername == "postgresql":
            parsed = parsed.set(drivername="postgresql+psycopg")
        self.sqlite = parsed.get_backend_name() == "sqlite"
        if self.sqlite:
            path = Path(parsed.database or "")
            if not path.exists() and not create:
                raise CatalogueError(f"{source}: no catalogue at {path} (a run writes one; "
                                     "`bench runs scan DIR` indexes existing runs)")
            if create:
                try:
                    path.parent.mkdir(parents=True, exist_ok=True)
                except OSError as exc:
                    raise CatalogueError(f"{source}: cannot create {path.parent}: "
                                         f"{exc.strerror}") from None
        try:
            self.engine = _engine(parsed)
        except (NoSuchModuleError, ImportError, ArgumentError) as exc:
            raise CatalogueError(f"{source}: {redacted(url)}: {exc}") from None
        self._guard(self._migrate)

    def _guard(self, work: Any, *args: Any) -> Any:
        try:
            return work(*args)
        except DBAPIError as exc:
            first = str(exc.orig).strip().splitlines()[0] if exc.orig else str(exc)
            raise CatalogueError(f"{self.source}: {redacted(self.url)}: {first}") from None

    def close(self) -> None:
        self.engine.dispose()

    def __enter__(self) -> Catalogue:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    # --- schema ---------------------------------------------------------------------------
    def revision(self) -> str | None:
        """The schema revision the database is at (None: no schema yet)."""
        with self.engine.connect() as conn:
            return _revision(conn)

    def _migrate(self) -> None:
        with self.engine.connect() as conn:
            if _revision(conn) == HEAD:
                return
        with self._writer() as conn:
            if not self.sqlite:
                conn.execute(sa.text(f"SELECT pg_advisory_xact_lock({PG_MIGRATION_LOCK})"))
            revision = _revision(conn)
            if revision == HEAD:  # another process migrated while this one waited
                return
            if revision is None and not sa.inspect(conn).get_table_names():
                _create(conn)  # a new, empty database: the head schema at once
                return
            from alembic import command
            from alembic.config import Config as AlembicConfig

            config = AlembicConfig()
            config.set_main_option("script_location", str(MIGRATIONS))
            config.attributes["connection"] = conn
            command.upgrade(config, "head")

    def _writer(self) -> Any:
        """A connection in a write transaction (``BEGIN IMMEDIATE`` on SQLite)."""
        conn = self.engine.connect().execution_options(sqlite_immediate=True)
        return _Transaction(conn)

    # --- writes -----------------------------------------------------------------------------
    def add(self, entry: Entry) -> None:
        """Add ``entry``, replacing the one of the same id (a re-scan, a run then its scan)."""
        self.add_many([entry])

    def add_many(self, entries: Sequence[Entry]) -> None:
        """Add ``entries`` in one transaction (replacing those of the same ids)."""
        if entries:
            self._guard(self._add_many, entries)

    def _add_many(self, entries: Sequence[Entry]) -> None:
        indexed = now_ns()
        ids = [e.id for e in entries]
        with self._writer() as conn:
            for chunk in _chunks(ids, 500):
                conn.execute(checks.delete().where(checks.c.run_id.in_(chunk)))
                conn.execute(metrics.delete().where(metrics.c.run_id.in_(chunk)))
                conn.execute(runs.delete().where(runs.c.id.in_(chunk)))
            conn.execute(runs.insert(), [run_row(e, indexed) for e in entries])
            checked = check_rows(list(entries))
            if checked:
                conn.execute(checks.insert(), checked)
            measured = metric_rows(list(entries))
            if measured:
                conn.execute(metrics.insert(), measured)

    # --- reads ------------------------------------------------------------------------------
    def find(self, query: Query) -> list[dict[str, Any]]:
        """The runs matching ``query``, newest first (the ``runs`` columns but ``record``)."""
        return list(self._guard(self._find, query))

    def _find(self, query: Query) -> list[dict[str, Any]]:
        statement = sa.select(*LIST_COLUMNS)
        for column, value in ((runs.c.dut_serial, query.dut), (runs.c.protocol, query.protocol),
                              (runs.c.status, query.status), (runs.c.bench_id, query.bench)):
            if value is not None:
                statement = statement.where(column == value)
        if query.since_ns is not None:
            statement = statement.where(runs.c.start_time_ns >= query.since_ns)
        for where in query.where:
            compare = getattr(metrics.c.value, OPS[where.op])(where.value)
            statement = statement.where(sa.exists().where(
                metrics.c.run_id == runs.c.id, metrics.c.name == where.metric, compare))
        statement = statement.order_by(runs.c.start_time_ns.desc(), runs.c.id)
        if query.limit is not None:
            statement = statement.limit(query.limit)
        with self.engine.connect() as conn:
            return [_decoded(dict(row._mapping)) for row in conn.execute(statement)]

    def get(self, run_id: str) -> dict[str, Any]:
        """One run's whole record (with checks and metrics) by its id or a unique prefix of it
        (4 characters at least); ``UsageError`` (exit 2) when none or several match."""
        return dict(self._guard(self._get, run_id))

    def _get(self, run_id: str) -> dict[str, Any]:
        if len(run_id) < 4:
            raise UsageError(f"run id {run_id!r}: give at least 4 characters")
        with self.engine.connect() as conn:
            found = conn.execute(sa.select(runs).where(runs.c.id.like(f"{_escaped(run_id)}%",
                                                                      escape="\\"))
                                 .limit(2)).all()
            if not found:
                raise UsageError(f"run id {run_id!r}: no such run in {redacted(self.url)}")
            if len(found) > 1:
                raise UsageError(f"run id {run_id!r}: names more than one run; give more of it")
            row = _decoded(dict(found[0]._mapping))
            row["record"] = json.loads(row["record"])
            row["checks"] = [dict(r._mapping) for r in conn.execute(
                sa.select(checks.c.name, checks.c.passed, checks.c.value, checks.c.low,
                          checks.c.high, checks.c.unit)
                .where(checks.c.run_id == row["id"]).order_by(checks.c.id))]
            row["metrics"] = {r.name: r.value for r in conn.execute(
                sa.select(metrics.c.name, metrics.c.value)
                .where(metrics.c.run_id == row["id"]).order_by(metrics.c.name))}
            return row

    def count(self) -> int:
        with self.engine.connect() as conn:
            return int(conn.execute(sa.select(sa.func.count()).select_from(runs)).scalar_one())


class _Transaction:
    """``with`` a connection in a transaction that commits on success, rolls back otherwise."""

    def __init__(self, conn: Connection) -> None:
        self.conn = conn

    def __enter__(self) -> Connection:
        self.conn.begin()
        return self.conn

    def __exit__(self, exc_type: type[BaseException] | None, *_exc: object) -> None:
        try:
            if exc_type is None:
                self.conn.commit()
            else:
                self.conn.rollback()
        finally:
            self.conn.close()


def _engine(url: sa.URL) -> Engine:
    if url.get_backend_name() != "sqlite":
        return sa.create_engine(url, pool_pre_ping=True)
    engine = sa.create_engine(url, connect_args={"timeout": SQLITE_TIMEOUT_S})

    @event.listens_for(engine, "connect")
    def _connect(dbapi_connection: Any, _record: Any) -> None:
        dbapi_connection.isolation_level = None  # SQLAlchemy emits BEGIN itself (below)
        cursor = dbapi_connection.cursor()
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute(f"PRAGMA busy_timeout={int(SQLITE_TIMEOUT_S * 1000)}")
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.close()

    @event.listens_for(engine, "begin")
    def _begin(conn: Connection) -> None:
        immediate = conn.get_execution_options().get("sqlite_immediate", False)
        conn.exec_driver_sql("BEGIN IMMEDIATE" if immediate else "BEGIN")

    return engine


def _create(conn: Connection) -> None:
    """The head schema in an empty database, stamped ``HEAD`` as Alembic would (what the
    migrations make: the tests compare the two), without importing Alembic."""
    metadata.create_all(conn)
    version = sa.Table("alembic_version", sa.MetaData(),
                       sa.Column("version_num", sa.String(32), primary_key=True))
    version.create(conn)
    conn.execute(version.insert().values(version_num=HEAD))


def _revision(conn: Connection) -> str | None:
    if not sa.inspect(conn).has_table("alembic_version"):
        return None
    value = conn.execute(sa.text("SELECT version_num FROM alembic_version")).scalar()
    return None if value is None else str(value)


def _decoded(row: dict[str, Any]) -> dict[str, Any]:
    row["calibrations"] = json.loads(row["calibrations"])
    return row


def _escaped(text: str) -> str:
    return text.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_")


def _chunks(items: Sequence[str], size: int) -> Iterable[Sequence[str]]:
    for start in range(0, len(items), size):
        yield items[start:start + size]
