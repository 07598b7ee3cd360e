"""``bench study``: a parameter study on Dask (local processes, or a dask.distributed cluster)."""

from __future__ import annotations

import time
from pathlib import Path

import click

from bench.cli.common import emit_json, json_option


@click.command()
@click.argument("study_file", type=click.Path(path_type=Path), metavar="STUDY.toml")
@click.option("--out", type=click.Path(path_type=Path), default=None,
              help="Study directory [default: runs/studies/<name>]; run again to resume.")
@click.option("--workers", type=click.IntRange(min=1, max=256), default=None,
              help="Local worker processes [default: one per core].")
@click.option("--scheduler", metavar="tcp://HOST:PORT", default=None,
              help="Use an existing dask.distributed scheduler (its workers need iwm-bench "
                   "installed) instead of a local cluster.")
@click.option("--dashboard", is_flag=True,
              help="Serve the local cluster's Dask dashboard (costs about 1 s at start).")
@click.option("--retry-failed", is_flag=True, help="Compute failed points again.")
@json_option
def study(study_file: Path, out: Path | None, workers: int | None, scheduler: str | None,
          dashboard: bool, retry_failed: bool, as_json: bool) -> None:
    """Run a parameter study: every point of STUDY.toml (grid, random or sobol design) for every
    road seed, as a vibration, motor or bench run, on Dask. Writes results.parquet, study.json and
    report.md with figures into --out; a second run on the same --out computes only the missing
    points. Ctrl-C keeps every finished point. Format: docs/study.md.

    A bad study file, a bad value of any point, or an --out holding another study exits 3.
    """
    started = time.perf_counter()
    if workers is not None and scheduler is not None:
        raise click.UsageError("--workers and --scheduler exclude each other")
    if dashboard and scheduler is not None:
        raise click.UsageError("--dashboard is the local cluster's: a --scheduler has its own")
    if scheduler is None:  # first: the workers' server preloads while this process imports
        from bench.study.launch import start_forkserver

        start_forkserver()
    from bench.study import ClusterOptions, run_study

    def announce(text: str) -> None:
        click.echo(text, err=True)  # unwrapped: paths and addresses stay whole

    result = run_study(study_file, out, ClusterOptions(workers=workers, scheduler=scheduler,
                                                       dashboard=dashboard),
                       retry_failed=retry_failed, announce=announce, started=started)
    c = result.info["counts"]
    if result.complete:
        announce(f"study {result.plan.study.name}: complete, {c['done']} rows "
                 f"({c['computed']} computed, {c['reused']} reused, {c['failed']} failed) in "
                 f"{result.info['wall_s']:.1f} s")
        announce(f"  results: {result.out / 'results.parquet'}")
        announce(f"  report:  {result.out / 'report.md'}")
    if as_json:
        emit_json({**result.info, "out": str(result.out)})
    if not result.complete:
        why = f" ({result.info['lost']})" if result.info.get("lost") else ""
        announce(f"study {result.plan.study.name}: interrupted{why}, {c['done']} of "
                 f"{c['tasks']} rows kept in {result.out}; run the same command again to resume")
        raise click.exceptions.Abort()
