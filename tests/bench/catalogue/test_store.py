"""The catalogue's store on SQLite and on a real PostgreSQL server: its schema from the Alembic
migrations, filters and order of ``list``, ids, and many writers at once losing nothing."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from alembic.config import Config as AlembicConfig
from alembic.script import ScriptDirectory

from bench.catalogue import Catalogue, CatalogueError, Query, Where
from bench.catalogue.store import HEAD, MIGRATIONS
from bench.errors import UsageError
from tests.bench.catalogue.synthetic import T0_NS, entry

REPO = Path(__file__).resolve().parents[3]
WRITES_PER_PROCESS = 200


def test_head_is_the_newest_migration() -> None:
    config = AlembicConfig()
    config.set_main_option("script_location", str(MIGRATIONS))
    assert ScriptDirectory.from_config(config).get_current_head() == HEAD


def test_the_migrations_make_the_schema_a_new_catalogue_is_created_with(
        catalogue_url: str) -> None:
    """A new catalogue is created from ``schema.py`` at once; the Alembic migrations, run on an
    empty database, must make exactly that schema (Alembic's own comparison finds nothing)."""
    import sqlalchemy as sa
    from alembic import command
    from alembic.autogenerate import compare_metadata
    from alembic.runtime.migration import MigrationContext

    from bench.catalogue.schema import metadata

    engine = sa.create_engine(catalogue_url.replace("postgresql://", "postgresql+psycopg://"))
    with engine.begin() as conn:
        config = AlembicConfig()
        config.set_main_option("script_location", str(MIGRATIONS))
        config.attributes["connection"] = conn
        command.upgrade(config, "head")
    with engine.connect() as conn:
        assert compare_metadata(MigrationContext.configure(conn), metadata) == []
    engine.dispose()
    with Catalogue(catalogue_url) as catalogue:  # opened: at head already, nothing to do
        assert catalogue.revision() == HEAD


def test_a_new_catalogue_is_migrated_to_head(catalogue_url: str) -> None:
    with Catalogue(catalogue_url) as catalogue:
        assert catalogue.revision() == HEAD
        assert catalogue.count() == 0
    with Catalogue(catalogue_url) as again:  # opening it again migrates nothing, loses nothing
        assert again.revision() == HEAD


def test_list_filters_and_orders_newest_first(catalogue_url: str) -> None:
    entries = [entry(i, dut_count=5) for i in range(100)]
    with Catalogue(catalogue_url) as catalogue:
        catalogue.add_many(entries)
        found = catalogue.find(Query(dut="M-0003", protocol="hold"))
        expected = [e for e in entries if e.dut_serial == "M-0003" and e.protocol == "hold"]
        assert [r["id"] for r in found] == [e.id for e in sorted(
            expected, key=lambda e: -e.start_time_ns)]
        since = T0_NS + 50 * 60_000_000_000
        recent = catalogue.find(Query(since_ns=since, status="fail"))
        assert {r["id"] for r in recent} == {e.id for e in entries
                                             if e.start_time_ns >= since and e.status == "fail"}
        rippled = catalogue.find(Query(where=[Where("loaded.torque_ripple_pct", ">", 11.0)],
                                       bench="bench-1"))
        assert {r["id"] for r in rippled} == {
            e.id for e in entries if e.metrics["loaded.torque_ripple_pct"] > 11.0
            and e.bench_id == "bench-1"}
        assert len(catalogue.find(Query(limit=7))) == 7


def test_get_by_prefix_with_checks_and_metrics(catalogue_url: str) -> None:
    one = entry(1)
    with Catalogue(catalogue_url) as catalogue:
        catalogue.add_many([one, entry(2)])
        record = catalogue.get(one.id[:8])
        assert record["id"] == one.id and record["record"] == {"synthetic": 1}
        assert record["metrics"] == one.metrics
        assert record["checks"][0]["name"] == "loaded_torque_mean"
        catalogue.add(one)  # the same run again (a re-scan) replaces it, no duplicate
        assert catalogue.count() == 2
        with pytest.raises(UsageError, match="no such run"):
            catalogue.get("ffffffff-0000")
        with pytest.raises(UsageError, match="at least 4"):
            catalogue.get("ab")


def test_two_processes_writing_at_once_lose_no_run(catalogue_url: str) -> None:
    """Both open the new catalogue at once (one migrates, the other waits and finds it done),
    then each adds 200 runs, one transaction each."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    writers = [subprocess.Popen([sys.executable, "-m", "tests.bench.catalogue.writer",
                                 catalogue_url, name, str(WRITES_PER_PROCESS)], cwd=REPO,
                                env=env, stderr=subprocess.PIPE, text=True)
               for name in ("a", "b")]
    for writer in writers:
        _, err = writer.communicate(timeout=240)
        assert writer.returncode == 0, err
    with Catalogue(catalogue_url) as catalogue:
        rows = catalogue.find(Query())
    assert len(rows) == 2 * WRITES_PER_PROCESS
    assert len({r["id"] for r in rows}) == 2 * WRITES_PER_PROCESS
    assert {r["host"] for r in rows} == {"a", "b"}


def test_bad_urls_are_one_clear_error(tmp_path: Path) -> None:
    with pytest.raises(CatalogueError, match="not a database URL"):
        Catalogue("postgresql://x:notaport/db", source="--catalogue")
    with pytest.raises(CatalogueError, match="no catalogue at"):
        Catalogue(f"sqlite:///{tmp_path / 'none.sqlite'}", create=False)
    with pytest.raises(CatalogueError, match="BENCH_CATALOGUE: postgresql"):
        Catalogue(f"postgresql+psycopg://nobody:secret@/x?host={tmp_path}",
                  source="BENCH_CATALOGUE")
