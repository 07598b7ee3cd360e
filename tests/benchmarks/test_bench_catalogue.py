"""Catalogue listing speed (``make bench``): 10,000 runs indexed through the catalogue's own API
(``Catalogue.add_many``, SQLite), then ``bench runs list`` with two filters (``--dut`` and
``--protocol``: 100 of the 10,000 match) must answer in at most 0.2 s of the command's own work.

The command's own work is what the ``bench runs list`` process does beyond starting: the
interpreter and the import of every module the command runs (``bench.cli``, ``bench.cli.runs``,
``bench.catalogue``: SQLAlchemy) are its start-up. Measured two ways, both required within 0.2 s:

- **against a peer in the same run**: the wall time of the ``bench runs list ...`` process minus
  that of a peer process doing exactly its start-up (``python -c "import bench.cli,
  bench.cli.runs, bench.catalogue, sqlalchemy.dialects.sqlite"``), the fastest of 11 each,
  interleaved (the load of a shared machine only ever adds to a wall time);
- **in-process**: in a fresh interpreter with ``bench.cli``, ``bench.cli.runs`` and
  ``bench.catalogue`` imported, the ``main([...])`` call alone (open the catalogue, with its
  lazy import of SQLAlchemy's SQLite dialect, query, print), median of 11 processes.

The start-up itself (bare interpreter vs the peer) is printed too: most of it is importing
SQLAlchemy, which depends on the machine's load, not on the catalogue's size.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from bench.catalogue import Catalogue, Query
from tests.bench.catalogue.synthetic import entry

REPO = Path(__file__).resolve().parents[2]
RUNS = 10_000
LIMIT_S = 0.2
REPEATS = 11
START_UP = "import bench.cli, bench.cli.runs, bench.catalogue, sqlalchemy.dialects.sqlite"
IN_PROCESS = f"""
import contextlib, io, sys, time
{START_UP}
out = io.StringIO()
started = time.perf_counter()
with contextlib.redirect_stdout(out):
    code = bench.cli.main(sys.argv[1:])
elapsed = time.perf_counter() - started
assert code == 0, code
print(elapsed, out.getvalue().count('"id"'))
"""


def _wall(args: list[str], env: dict[str, str]) -> float:
    started = time.perf_counter()
    subprocess.run(args, check=True, env=env, cwd=REPO, stdout=subprocess.DEVNULL)
    return time.perf_counter() - started


def test_list_with_two_filters_over_10000_runs(tmp_path: Path) -> None:
    path = tmp_path / "catalogue.sqlite"
    started = time.perf_counter()
    with Catalogue(str(path)) as catalogue:
        catalogue.add_many([entry(i) for i in range(RUNS)])
        assert catalogue.count() == RUNS
        expected = catalogue.find(Query(dut="M-0007", protocol="load-sweep"))
    index_s = time.perf_counter() - started
    assert len(expected) == 100
    env = {k: v for k, v in os.environ.items() if k != "BENCH_CATALOGUE"}
    args = ["runs", "list", "--dut", "M-0007", "--protocol", "load-sweep", "--json",
            "--catalogue", str(path)]
    command = [sys.executable, "-m", "bench", *args]
    peer = [sys.executable, "-c", START_UP]
    bare = [sys.executable, "-c", "pass"]
    for warm in (command, peer):  # the file cache and the bytecode of both
        _wall(warm, env)
    listed, started_only, interpreter = [], [], []
    for _ in range(REPEATS):
        listed.append(_wall(command, env))
        started_only.append(_wall(peer, env))
        interpreter.append(_wall(bare, env))
    # the fastest of each: on a loaded machine the noise only ever adds to a wall time
    own_vs_peer = min(listed) - min(started_only)
    in_process = []
    for _ in range(REPEATS):
        done = subprocess.run([sys.executable, "-c", IN_PROCESS, *args], check=True, env=env,
                              cwd=REPO, capture_output=True, text=True)
        elapsed, count = done.stdout.split()
        assert int(count) == 100
        in_process.append(float(elapsed))
    own_in_process = statistics.median(in_process)
    print(f"\n{RUNS} runs indexed in {index_s:.2f} s; bench runs list (2 filters, 100 of "
          f"{RUNS} found), fastest of {REPEATS}: process {min(listed):.3f} s, peer (start-up "
          f"only) {min(started_only):.3f} s, bare interpreter {min(interpreter):.3f} s; own "
          f"work {own_vs_peer:.3f} s against the peer, {own_in_process:.3f} s in-process "
          "(median)")
    assert own_vs_peer <= LIMIT_S, f"{own_vs_peer:.3f} s against the peer"
    assert own_in_process <= LIMIT_S, f"{own_in_process:.3f} s in-process"
