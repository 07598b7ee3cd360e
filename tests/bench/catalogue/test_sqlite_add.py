"""A run added to an existing SQLite catalogue with ``sqlite3`` (``bench.catalogue.sqlite_add``,
what ``bench run`` does at its end) writes exactly the rows ``Catalogue.add`` writes, and does
not import SQLAlchemy; a missing or older catalogue is left to ``Catalogue``."""

from __future__ import annotations

import json
import math
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from bench.catalogue import Catalogue, CatalogueError
from bench.catalogue.entry import CheckRow
from bench.catalogue.locate import sqlite_file
from bench.catalogue.rows import CHECK_COLUMNS, METRIC_COLUMNS, RUN_COLUMNS
from bench.catalogue.schema import checks, metrics, runs
from bench.catalogue.sqlite_add import add_to_existing
from tests.bench.catalogue.synthetic import entry

REPO = Path(__file__).resolve().parents[3]


def test_the_rows_have_the_tables_columns_in_order() -> None:
    assert tuple(c.name for c in runs.c) == RUN_COLUMNS
    assert ("id", *CHECK_COLUMNS) == tuple(c.name for c in checks.c)
    assert tuple(c.name for c in metrics.c) == METRIC_COLUMNS


def _rows(path: Path) -> dict[str, list[tuple]]:
    with sqlite3.connect(path) as connection:
        return {table: sorted(connection.execute(f"SELECT * FROM {table}").fetchall(),
                              key=repr)
                for table in ("runs", "checks", "metrics")}


def _without_indexed_at(rows: dict[str, list[tuple]]) -> dict[str, list[tuple]]:
    at = RUN_COLUMNS.index("indexed_at_ns")
    return {**rows, "runs": [r[:at] + r[at + 1:] for r in rows["runs"]]}


def test_the_same_rows_as_catalogue_add_and_a_run_again_replaces_itself(tmp_path: Path) -> None:
    run = entry(7)
    run.checks.append(CheckRow("no_value", False, None, None, 3.0, ""))  # NULLs and a False
    run.metrics["missing"] = None
    run.metrics["nan"] = math.nan
    run.config_git_dirty = True
    by_sqlalchemy, by_sqlite3 = tmp_path / "a.sqlite", tmp_path / "b.sqlite"
    with Catalogue(str(by_sqlalchemy)) as catalogue:
        catalogue.add(run)
    with Catalogue(str(by_sqlite3)):
        pass  # created, at HEAD, empty
    url = f"sqlite:///{by_sqlite3}"
    assert add_to_existing(by_sqlite3, run, url, "test")
    assert _without_indexed_at(_rows(by_sqlite3)) == _without_indexed_at(_rows(by_sqlalchemy))
    assert add_to_existing(by_sqlite3, run, url, "test")  # the same run again: replaced
    with Catalogue(url) as catalogue:
        assert catalogue.count() == 1
        found = catalogue.get(run.id)
    assert len(found["checks"]) == 2 and found["metrics"]["missing"] is None
    assert found["record"] == {"synthetic": 7} and found["config_git_dirty"] is True


def test_a_missing_or_older_catalogue_is_left_to_the_catalogue(tmp_path: Path) -> None:
    missing = tmp_path / "none.sqlite"
    assert not add_to_existing(missing, entry(1), f"sqlite:///{missing}", "test")
    assert not missing.exists()  # not even an empty file
    empty = tmp_path / "empty.sqlite"
    sqlite3.connect(empty).close()  # a database without a schema
    assert not add_to_existing(empty, entry(1), f"sqlite:///{empty}", "test")
    older = tmp_path / "older.sqlite"
    with Catalogue(str(older)):
        pass
    with sqlite3.connect(older) as connection:
        connection.execute("UPDATE alembic_version SET version_num = '0000'")
    assert not add_to_existing(older, entry(1), f"sqlite:///{older}", "test")
    assert _rows(older)["runs"] == []


def test_not_a_database_is_one_line_naming_where(tmp_path: Path) -> None:
    path = tmp_path / "catalogue.sqlite"
    path.write_bytes(b"this is not a database, " * 100)
    with pytest.raises(CatalogueError) as raised:
        add_to_existing(path, entry(1), f"sqlite:///{path}", "[catalogue] url")
    message = str(raised.value)
    assert message == f"[catalogue] url: sqlite:///{path}: file is not a database"


def test_only_plain_sqlite_file_urls_take_the_quick_way() -> None:
    assert sqlite_file("sqlite:////runs/catalogue.sqlite") == Path("/runs/catalogue.sqlite")
    for url in ("postgresql+psycopg://x@/db", "sqlite://", "sqlite:///",
                "sqlite:////runs/c.sqlite?mode=ro", "sqlite:////runs/a%20b.sqlite",
                "sqlite+pysqlite:////runs/c.sqlite"):
        assert sqlite_file(url) is None, url


def test_a_run_into_an_existing_catalogue_does_not_import_sqlalchemy(tmp_path: Path) -> None:
    run_dir = tmp_path / "run-1"
    run_dir.mkdir()
    with Catalogue(str(tmp_path / "catalogue.sqlite")):
        pass  # the first run of a runs directory creates it (through SQLAlchemy)
    code = (
        "import json, sys; from pathlib import Path; from bench.catalogue import record_run; "
        f"where = record_run(Path({str(run_dir)!r}), {{'protocol': 'step-load', "
        "'status': 'success', 'passed': True, 'reason': 'completed', "
        "'traceability': {}}, {'start_time_ns': '1', 'run_id': 'run-0001'}, None); "
        "print(json.dumps([where, 'sqlalchemy' in sys.modules]))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, cwd=REPO)
    assert done.returncode == 0, done.stderr
    where, imported = json.loads(done.stdout)
    assert where == f"sqlite:///{(tmp_path / 'catalogue.sqlite').resolve()}"
    assert imported is False
    with Catalogue(where) as catalogue:
        assert catalogue.get("run-0001")["protocol"] == "step-load"
