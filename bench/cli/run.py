"""``bench run PROTOCOL``: the options of a protocol run, its progress bar and its printout
(the run itself: :func:`bench.session.bench_run.execute`).

``bench run step-load`` with no other argument runs the paper's test on the simulated bench
(``configs/bench/sim.toml`` + ``configs/protocols/step-load.toml``) on the virtual clock, and
writes ``runs/<timestamp>-step-load/run.mcap`` and ``summary.json``.

Exit codes: 0 acceptance passed, 1 acceptance failed, 3 bad config (or a tick rate the RS485
line cannot carry, or too little free space for the recording), 4 aborted by the safety
supervisor (limit, fault, e-stop, a recording that can no longer be written) or an error.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import click
from rich.progress import (
    BarColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from bench.cli.common import (
    console,
    emit_json,
    err_console,
    json_option,
    open_view,
    set_option,
    view_option,
)
from bench.config import DEFAULT_BENCH_CONFIG
from bench.errors import ChecksFailed, RunAborted
from bench.protocols import PROTOCOLS
from bench.session.bench_run import RunResult, execute
from bench.session.files import json_text

if TYPE_CHECKING:
    from bench.viewer.live import ViewTarget

SUMMARIES = {name: protocol.SUMMARY for name, protocol in PROTOCOLS.items()}


class _progress:
    """A rich progress bar fed by the runner's per-tick callback (stderr, transient)."""

    def __init__(self, name: str, total: int) -> None:
        self.bar = Progress(TextColumn(f"[bold]{name}[/]"), BarColumn(),
                            TextColumn("{task.completed}/{task.total} ticks"),
                            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                            console=err_console, transient=True)
        self.task = self.bar.add_task(name, total=total)
        self.every = max(1, total // 100)

    def __enter__(self) -> _progress:
        self.bar.start()
        return self

    def __exit__(self, *_exc: object) -> None:
        self.bar.stop()

    def __call__(self, done: int, total: int) -> None:
        if done % self.every == 0 or done == total:
            self.bar.update(self.task, completed=done)


def _announce(line: str) -> None:
    console.print(line, markup=False, highlight=False)


def _print(result: RunResult, run_dir: Path) -> None:
    summary = result.summary_data or {}  # as written to summary.json (or shown: not written)
    colour = {"success": "green", "fail": "yellow", "abort": "red"}[result.status]
    console.print(f"[bold {colour}]{result.protocol}: {result.status}[/] ({result.reason}), "
                  f"{result.ticks} ticks in {result.wall_s:.2f} s wall")
    for check in result.checks:
        style = "green" if check.passed else "red"
        console.print(f"  [{style}]{check.line()}[/]")
    metrics = result.metrics
    if "loaded" in metrics:
        loaded, no_load = metrics["loaded"], metrics["no_load"]
        console.print(
            f"  no load: {no_load['speed_mean_rad_s']:.2f} rad/s, "
            f"{no_load['torque_mean_nm']:.2f} Nm; loaded: "
            f"{loaded['speed_mean_rad_s']:.2f} rad/s, {loaded['torque_mean_nm']:.2f} Nm, "
            f"torque ripple {loaded['torque_ripple_pct']:.1f} %, "
            f"speed ripple {loaded['speed_ripple_pct']:.1f} %; speed dip "
            f"{metrics['speed_dip_rad_s']:.2f} rad/s")
    for level in metrics.get("levels", []):
        console.print(
            f"  {level['load_nm']:g} Nm: torque {level['torque_mean_nm']:.2f} Nm, ripple "
            f"{level['torque_ripple_nm']:.2f} Nm ({level['torque_ripple_pct']:.1f} %), speed "
            f"ripple {level['speed_ripple_pct']:.1f} %")
    if "map_points" in metrics:
        console.print(f"  map: {metrics['map_points_measured']} of {metrics['map_points_kept']} "
                      f"points measured, {metrics['map_points_settled']} settled")
    if "brake_temperature_max_c" in metrics:
        hottest = metrics["brake_temperature_max_c"]
        console.print(f"  brake coil temperature at most {hottest:.1f} °C")
    for step in result.safe_sequence.steps:
        mark = "ok" if step.confirmed else "NOT CONFIRMED"
        console.print(f"  safe sequence: {step.name}: {mark} ({step.elapsed_s:.3f} s)")
    if result.faults:
        counted = ", ".join(f"{k} x{v}" for k, v in sorted(result.faults.items()))
        console.print(f"  faults counted: {counted}")
    trace = summary.get("traceability", {})
    console.print(f"  run id: {trace.get('run_id')}; DUT {trace.get('dut_serial') or '-'}, "
                  f"operator {trace.get('operator')}, bench {trace.get('bench_id')}")
    for cal in trace.get("calibrations", []):
        if cal["expired"]:
            err_console.print(f"[bold yellow]warning: the {cal['instrument']}'s calibration "
                              f"{cal['id']} was due on {cal['due']}[/]")
    if "catalogue" in summary:
        console.print(f"  catalogue: {summary['catalogue']}")
    if "catalogue_error" in summary:
        err_console.print(f"not catalogued: {summary['catalogue_error']}", style="bold yellow",
                          soft_wrap=True, markup=False)
    mcap = run_dir / "run.mcap"
    written = "NOT WRITTEN (on stderr)" if result.summary_error else run_dir / "summary.json"
    console.print(f"  recording: {mcap}\n  summary:   {written}")
    for name, path in summary.get("outputs", {}).items():
        console.print(f"  {name}: {path}", markup=False)
    console.print(f"  view:    bench view {mcap}\n  analyze: bench analyze {mcap}\n"
                  f"  replay:  bench replay {mcap}")


def _exit(result: RunResult, as_json: bool) -> None:
    if result.warning:
        err_console.print(f"[bold red]{result.warning}[/]", soft_wrap=True)
    lost = ""
    if result.summary_error:  # the summary is on the console instead: the exit stays honest
        lost = (f"summary.json not written ({result.summary_error}): the summary is on "
                f"{'stdout' if as_json else 'stderr'}")
    if result.status == "abort":
        raise RunAborted(f"run aborted: {result.reason}" + (f"; {lost}" if lost else ""))
    if result.status == "fail":
        raise ChecksFailed(result.reason + (f"; {lost}" if lost else ""))
    if lost:
        err_console.print(f"bench: warning: {lost}", soft_wrap=True, markup=False)


def _protocol_command(name: str) -> click.Command:
    @click.command(name=name)
    @click.option("--config", "config_path", type=click.Path(path_type=Path),
                  default=DEFAULT_BENCH_CONFIG, show_default="configs/bench/sim.toml",
                  help="Bench configuration file.")
    @click.option("--out", type=click.Path(path_type=Path), default=None,
                  help="Run directory (default: runs/<timestamp>-<protocol>).")
    @click.option("--realtime", is_flag=True,
                  help="Real-time clock (always on the hardware backend).")
    @click.option("--dut", default=None, metavar="SERIAL",
                  help="Serial number of the device under test (required on hardware unless "
                  "[bench] dut_serial names a fixed one).")
    @click.option("--operator", default=None,
                  help="Who runs the test (default: the OS user).")
    @view_option
    @set_option
    @json_option
    def command(config_path: Path, out: Path | None, realtime: bool, dut: str | None,
                operator: str | None, view: ViewTarget | None, overrides: tuple[str, ...],
                as_json: bool) -> None:
        with open_view(view, sweep=name == "efficiency-map") as live:
            result, run_dir = execute(name, config_path=config_path, overrides=overrides,
                                      out=out, realtime=realtime, view=live,
                                      progress=None if as_json else _progress,
                                      dut=dut, operator=operator,
                                      announce=None if as_json else _announce)
            if as_json:
                emit_json(result.summary_data)
            else:
                _print(result, run_dir)
                if result.summary_error:
                    err_console.print(json_text(result.summary_data), soft_wrap=True,
                                      markup=False, highlight=False)
        _exit(result, as_json)

    command.help = (f"Run the {name} protocol: {SUMMARIES[name]}. Record it, check it. "
                    "Exit 0 pass, 1 acceptance failed, 3 bad config, 4 aborted.")
    return command


@click.group()
def run() -> None:
    """Run a protocol on the bench (simulated by default) and record it to MCAP."""


for _name in PROTOCOLS:
    run.add_command(_protocol_command(_name))
