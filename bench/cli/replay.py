"""``bench replay RUN.mcap``: the recorded torque into the quarter car, with and without ripple.

Writes ``replay.mcap`` (``/replay/...`` topics with 3D transforms), ``replay.json`` and the
Figs. 9-16 PNGs to ``--out`` (default: ``replay/`` beside the recording). Exit 3 for a missing,
unreadable or non-MCAP recording, or one without the requested torque topic.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click
from rich.table import Table

from bench.cli.common import (
    SEED,
    SPEED_M_S,
    console,
    emit_json,
    json_option,
    set_option,
    view_option,
)
from bench.replay import TORQUE_SOURCES, ReplayOptions, replay_recording
from sim.road_classes import ROAD_CLASSES


@click.command()
@click.argument("recording", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--road", "road_class", type=click.Choice(list(ROAD_CLASSES), case_sensitive=False),
              default="B", show_default=True, help="ISO 8608 road class.")
@click.option("--speed", type=SPEED_M_S, default=30.0,
              show_default=True, help="Vehicle speed in m/s.")
@click.option("--seed", type=SEED, default=0, show_default=True, help="Road seed.")
@click.option("--torque", type=click.Choice(TORQUE_SOURCES), default=None,
              help="sensor: /bench/sensor torque_nm (the default); truth: /sim/motor te_nm "
                   "(simulated runs; the default for a pure-model recording, which has no "
                   "sensor).")
@click.option("--ripple-only", is_flag=True,
              help="Fe from the ripple alone: the torque minus its centred 50 ms moving mean "
                   "(docs/vibration.md; the paper's eq. 5 uses the full torque).")
@click.option("--vehicle", "vehicle_file", type=click.Path(path_type=Path, dir_okay=False),
              default=None, help="Vehicle file (default: the recording's stored [vehicle], "
              "else configs/vehicle/paper.toml).")
@click.option("--out", type=click.Path(path_type=Path, file_okay=False), default=None,
              help="Output directory (default: replay/ beside the recording).")
@view_option
@set_option
@json_option
def replay(recording: Path, road_class: str, speed: float, seed: int, torque: str | None,
           ripple_only: bool, vehicle_file: Path | None, out: Path | None, view: Any,
           overrides: tuple[str, ...], as_json: bool) -> None:
    """Replay RECORDING's torque (Fe = Te / r) into the quarter car on a seeded ISO 8608 road,
    with and without the motor force, and compare (the paper's §6, Figs. 9-16)."""
    options = ReplayOptions(road_class=road_class.upper(), speed_m_s=speed, seed=seed,
                            torque=torque, ripple_only=ripple_only)
    out_dir = out if out is not None else recording.parent / "replay"
    result = replay_recording(recording, options, out_dir=out_dir, vehicle_file=vehicle_file,
                              overrides=overrides)
    info = result.summary["replay"]
    for warning in (*info["recording_warnings"], *info["torque_warnings"]):
        click.echo(f"bench: warning: {warning}", err=True)  # one line, never wrapped
    if view is not None:  # a bench.viewer.ViewTarget
        from bench.replay.view import send_replay
        from bench.viewer import live_view

        try:
            with live_view(view, replay=True, announce=lambda m: click.echo(m, err=True)) as live:
                assert live is not None
                send_replay(live.stream, result, int(result.summary["replay"]["start_time_ns"]))
        except KeyboardInterrupt:  # Ctrl-C is how a served view is stopped
            pass
    if as_json:
        emit_json(result.summary)
    else:
        _print(result.summary)


def _pct(value: Any) -> str:
    return "n/a" if value is None else f"{value:+.1f} %"


def _print(summary: dict[str, Any]) -> None:
    info, road = summary["replay"], summary["road"]
    console.print(
        f"[bold]replay[/] {info['recording']}: {info['torque_source']} torque "
        f"({info['torque_topic']} {info['torque_field']}, {info['torque_samples']} samples"
        f"{'; ' + info['torque_note'] if info.get('torque_note') else ''}), "
        f"class {road['class']} road at {road['speed_m_s']:g} m/s (seed {road['seed']}, "
        f"RMS {road['rms_m'] * 1e3:.2f} mm), {summary['duration_s']:.2f} s at "
        f"dt {summary['dt_s'] * 1e3:g} ms"
    )
    centres = [f"{c:g}" for c in summary["window"]["centres_s"]]
    table = Table(show_edge=False, pad_edge=False)
    for column in ("signal", "RMS without", "RMS with", "RMS growth",
                   *(f"peak growth @ {c} s" for c in centres)):
        table.add_column(column, justify="left" if column == "signal" else "right")
    for name, s in summary["signals"].items():
        table.add_row(f"{name} ({s['unit']})", f"{s['rms_without']:.4g}", f"{s['rms_with']:.4g}",
                      _pct(s["rms_growth_pct"]),
                      *(_pct(s["peak_growth_pct"].get(c)) for c in centres))
    console.print(table)
    holding = summary["road_holding"]
    console.print(
        f"road holding: std(Ft)/static load {holding['without']['ft_std_over_static']:.3f} "
        f"without, {holding['with']['ft_std_over_static']:.3f} with; wheel unloaded "
        f"{holding['with']['unloaded_fraction'] * 100:.2f} % of the time with ripple"
    )
    outputs = info.get("outputs", {})
    if outputs:
        console.print(f"  replay: {outputs['mcap']}\n  json:   {outputs['json']}\n"
                      f"  plots:  {Path(outputs['mcap']).parent}/fig09_fn.png ... fig16_z2.png")
