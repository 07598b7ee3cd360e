"""``bench report RUN``: a run as a self-contained HTML page, and JUnit XML for CI.

RUN is a run directory, its ``run.mcap``, or a catalogue id. Exit codes: 0 written, 2 an unknown
id, 3 a run that cannot be read.
"""

from __future__ import annotations

from pathlib import Path

import click

from bench.cli.common import console
from bench.errors import InputFileError


@click.command()
@click.argument("run")
@click.option("--out", type=click.Path(path_type=Path), default=None,
              help="The HTML page (default: RUN_DIR/report.html).")
@click.option("--junit", type=click.Path(path_type=Path), default=None,
              help="Also write the acceptance checks as JUnit XML to this file.")
@click.option("--catalogue", "catalogue_url", default=None, metavar="URL|FILE",
              help="Where to look RUN up when it is an id (default: $BENCH_CATALOGUE, else "
              "runs/catalogue.sqlite).")
def report(run: str, out: Path | None, junit: Path | None, catalogue_url: str | None) -> None:
    """Write a run's report: metadata, checks, figures, events, bus statistics."""
    from bench.report.html import write_report
    from bench.report.junit import write_junit
    from bench.report.source import load

    path = Path(run)
    if not path.exists() and ("/" in run or run.endswith(".mcap")):
        raise InputFileError(run, "no such run directory or recording")
    if not path.exists():
        from bench.cli.runs import open_catalogue

        with open_catalogue(catalogue_url) as catalogue:
            path = Path(catalogue.get(run)["recording"])
    source = load(path)
    out = out or source.run_dir / "report.html"
    write_report(source, out)
    console.print(f"report: {out}")
    if junit is not None:
        write_junit(source, junit)
        console.print(f"junit:  {junit}")
