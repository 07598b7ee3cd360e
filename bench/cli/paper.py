"""``bench paper``: the paper end to end in one command, and its report.

Runs the pure motor model (the paper's simulation curves), the simulated bench (its experimental
curves), and the vibration replay with and without ripple, then writes ``report.md`` with every
number the paper states beside ours (``docs/paper.md``). Seeded and deterministic.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import click
from rich.progress import (
    BarColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

from bench.cli.common import (
    DURATION_S,
    SEED,
    SPEED_M_S,
    console,
    emit_json,
    err_console,
    json_option,
)
from bench.config import DEFAULT_BENCH_CONFIG, DEFAULT_MOTOR_CONFIG
from bench.paper import QUICK_DURATION_S, PaperOptions, reproduce_paper
from bench.paper.reproduce import QUICK_SEEDS, SEEDS
from bench.replay import TORQUE_SOURCES
from bench.session.files import new_run_directory
from sim.road_classes import ROAD_CLASSES


@click.command()
@click.option("--out", type=click.Path(path_type=Path, file_okay=False), default=None,
              help="Output directory (default: runs/<time>-paper).")
@click.option("--config", "bench_config", type=click.Path(path_type=Path, dir_okay=False),
              default=DEFAULT_BENCH_CONFIG, show_default="configs/bench/sim.toml",
              help="Bench configuration (the experimental curves and the vehicle).")
@click.option("--motor", "model_config", type=click.Path(path_type=Path, dir_okay=False),
              default=DEFAULT_MOTOR_CONFIG, show_default="configs/motor/paper.toml",
              help="Motor configuration of the pure-model run (the simulation curves).")
@click.option("--set", "bench_overrides", multiple=True, metavar="KEY=VALUE",
              help="Override a bench config value, e.g. --set ripple.flux_h5_pu=0.02 "
                   "(repeatable; the vehicle is part of the bench config).")
@click.option("--model-set", "model_overrides", multiple=True, metavar="KEY=VALUE",
              help="Override a value of the pure-model config (repeatable).")
@click.option("--duration", type=DURATION_S, default=None,
              help="Protocol duration in s for both runs (default: the protocol's 5 s).")
@click.option("--quick", is_flag=True,
              help=f"Shorter, for CI: --duration {QUICK_DURATION_S:g} and {QUICK_SEEDS} road "
                   f"seeds instead of {SEEDS}.")
@click.option("--road", "road_class", type=click.Choice(list(ROAD_CLASSES), case_sensitive=False),
              default="B", show_default=True, help="ISO 8608 road class of the replay.")
@click.option("--speed", type=SPEED_M_S, default=30.0,
              show_default=True, help="Vehicle speed of the replay in m/s.")
@click.option("--seed", type=SEED, default=0, show_default=True, help="Road seed of the replay.")
@click.option("--seeds", type=click.IntRange(min=1), default=None,
              help=f"Road seeds for the spread of the growth rates (default {SEEDS}).")
@click.option("--torque", type=click.Choice(TORQUE_SOURCES), default="truth", show_default=True,
              help="Torque replayed into the quarter car: the bench's ground truth or sensor.")
@click.option("--export-figures", type=click.Path(path_type=Path, file_okay=False),
              default=None, help="Also copy Figs. 4, 5, 10, 11 here (e.g. docs/figures).")
@json_option
def paper(out: Path | None, bench_config: Path, model_config: Path,
          bench_overrides: tuple[str, ...], model_overrides: tuple[str, ...],
          duration: float | None, quick: bool, road_class: str, speed: float, seed: int,
          seeds: int | None, torque: str, export_figures: Path | None, as_json: bool) -> None:
    """Reproduce the paper end to end: motor model, simulated bench, vibration with and without
    ripple, and a report of every number the paper states beside ours."""
    if quick:
        duration = QUICK_DURATION_S if duration is None else duration
        seeds = QUICK_SEEDS if seeds is None else seeds
    options = PaperOptions(
        bench_config=bench_config, model_config=model_config,
        bench_overrides=bench_overrides, model_overrides=model_overrides, duration_s=duration,
        road_class=road_class.upper(), speed_m_s=speed, seed=seed,
        torque=torque,
    )
    options.check()  # a bad config leaves no half-made run directory behind
    out_dir = new_run_directory(out, "paper", guard=None)
    if not as_json:
        console.print(f"bench paper: running the model, the bench and the replay into {out_dir}")
    with Progress(TextColumn("[bold]paper[/] {task.description}"), BarColumn(),
                  TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                  console=err_console, transient=True) as bar:
        task = bar.add_task("", total=1.0)

        def step(name: str, done: float) -> None:
            bar.update(task, completed=done, description=name.replace("_", " "))

        result = reproduce_paper(out_dir, options, seeds=seeds or SEEDS,
                                 export_figures=export_figures, progress=step)
    if as_json:
        emit_json({"out_dir": str(out_dir), "report": str(result.report_path),
                   "wall_s": result.wall_s, "claims": result.claims})
        return
    console.print(_table(result.claims))
    for row in result.claims:
        if row["reason"]:
            console.print(f"{row['number']:>2}. {row['status']}: {row['reason']}", markup=False,
                          highlight=False)
    console.print(f"report: {result.report_path}  ({result.wall_s['total']:.1f} s)")


def _value(value: Any, unit: str) -> str:
    if value is None or not math.isfinite(value):
        return ""
    value = 0.0 if abs(value) < 1e-9 else value
    number = f"{value:+.2f}" if unit in ("%", "points") else f"{value:.3g}"
    unit = {"%": "%", "% p-p": "%", "points": "pt"}.get(unit, unit)
    return f"{number} {unit}"


_STATUS = {"agrees": "[green]agrees[/]", "agrees (calibrated)": "[cyan]agrees (cal.)[/]",
           "agrees (by construction)": "[cyan]agrees (constr.)[/]",
           "differs": "[yellow]differs[/]", "not measurable": "[magenta]not measurable[/]"}


def _table(claims: list[dict[str, Any]]) -> Table:
    """The claims for an 80-column terminal (the full text is in report.md)."""
    table = Table(show_edge=False, pad_edge=False, caption="cal.: a config value was chosen to "
                  "match; constr.: computed from the paper's own inputs; the reason for every "
                  "row that is not a plain agreement below, the notes in report.md",
                  caption_justify="left")
    table.add_column("#", no_wrap=True, min_width=2)
    table.add_column("the paper says", no_wrap=True, overflow="ellipsis", max_width=19)
    table.add_column("paper", no_wrap=True, overflow="ellipsis", max_width=9)
    table.add_column("ours", justify="right", no_wrap=True, min_width=9)
    table.add_column("ripple", justify="right", no_wrap=True, min_width=7)
    table.add_column("", no_wrap=True, min_width=16)
    for row in claims:
        table.add_row(str(row["number"]), row["statement"], row["paper"],
                      _value(row["ours"], row["unit"]),
                      _value(row["ours_ripple_only"], row["unit"]),
                      _STATUS.get(row["status"], row["status"]))
    return table
