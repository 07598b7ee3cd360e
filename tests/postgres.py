"""A real PostgreSQL server for the tests: a throw-away cluster (initdb, pg_ctl) from the Debian
``postgresql`` package, on a Unix socket in its own temporary directory, no TCP port, trust
authentication, stopped at the end. PostgreSQL refuses to run as root: as root, the server runs
as the ``postgres`` user (``setpriv``). Where no server binaries exist the tests skip with the
reason (``.ci/install-postgresql`` installs them in CI)."""

from __future__ import annotations

import glob
import os
import pwd
import shutil
import subprocess
import tempfile
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

START_TIMEOUT_S = 60


def server_binaries() -> Path | None:
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"))
    return Path(found[-1]).parent if found else None


def skip_reason() -> str | None:
    """Why no server can be started here (None: it can)."""
    if os.environ.get("BENCH_TEST_POSTGRES_SKIP"):
        return f"PostgreSQL not installed: {os.environ['BENCH_TEST_POSTGRES_SKIP']}"
    if server_binaries() is None:
        return ("PostgreSQL not installed: no /usr/lib/postgresql/*/bin/initdb "
                "(.ci/install-postgresql installs the Debian package)")
    if os.geteuid() == 0:
        try:
            pwd.getpwnam("postgres")
        except KeyError:
            return "running as root and there is no postgres user to run the server as"
    return None


@contextmanager
def postgres_server() -> Iterator[str]:
    """Start a server; yields the SQLAlchemy URL of its ``postgres`` database."""
    bin_dir = server_binaries()
    assert bin_dir is not None
    base = Path(tempfile.mkdtemp(prefix="bench-pg-"))
    data, sock = base / "data", base / "sock"
    sock.mkdir()
    prefix: list[str] = []
    if os.geteuid() == 0:
        user = pwd.getpwnam("postgres")
        for path in (base, sock):
            os.chown(path, user.pw_uid, user.pw_gid)
        prefix = ["setpriv", f"--reuid={user.pw_uid}", f"--regid={user.pw_gid}",
                  "--clear-groups", "--"]
    env = {**os.environ, "LC_ALL": "C.UTF-8"}

    def run(*args: str) -> None:
        subprocess.run([*prefix, *args], check=True, env=env, cwd=base, capture_output=True,
                       timeout=START_TIMEOUT_S)

    try:
        run(str(bin_dir / "initdb"), "-D", str(data), "-U", "postgres", "--auth=trust",
            "--no-sync", "-E", "UTF8")
        run(str(bin_dir / "pg_ctl"), "-D", str(data), "-w", "-t", str(START_TIMEOUT_S),
            "-l", str(base / "server.log"), "-o",
            f"-k {sock} -c listen_addresses='' -c fsync=off -c max_connections=50", "start")
        yield f"postgresql+psycopg://postgres@/postgres?host={sock}"
    finally:
        subprocess.run([*prefix, str(bin_dir / "pg_ctl"), "-D", str(data), "-m", "immediate",
                        "-w", "stop"], env=env, cwd=base, capture_output=True, check=False,
                       timeout=START_TIMEOUT_S)
        shutil.rmtree(base, ignore_errors=True)


def new_database(server_url: str) -> str:
    """A new empty database on the server; its URL."""
    import sqlalchemy as sa

    name = f"t_{uuid.uuid4().hex[:12]}"
    engine = sa.create_engine(server_url, isolation_level="AUTOCOMMIT")
    with engine.connect() as conn:
        conn.execute(sa.text(f'CREATE DATABASE "{name}"'))
    engine.dispose()
    return server_url.replace("/postgres?", f"/{name}?")
