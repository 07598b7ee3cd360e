"""Fixtures of the catalogue tests: a catalogue URL on each backend (a SQLite file, and a
database of a real PostgreSQL server the tests start themselves, ``tests/postgres.py``)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.postgres import new_database, postgres_server, skip_reason


@pytest.fixture(scope="session")
def postgres_server_url() -> Iterator[str]:
    reason = skip_reason()
    if reason is not None:
        pytest.skip(reason)
    with postgres_server() as url:
        yield url


@pytest.fixture(params=["sqlite", "postgresql"])
def catalogue_url(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    """A new, empty catalogue's URL on SQLite, then on PostgreSQL."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'catalogue.sqlite'}"
    return new_database(request.getfixturevalue("postgres_server_url"))


@pytest.fixture(autouse=True)
def _no_catalogue_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("BENCH_CATALOGUE", raising=False)
