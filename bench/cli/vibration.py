"""``bench vibration``: the quarter car with and without the motor's torque ripple (§6.2)."""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import click
import numpy as np
from rich.table import Table

from bench.cli.common import (
    DURATION_S,
    SEED,
    SPEED_M_S,
    console,
    emit_json,
    json_option,
    load,
    set_option,
)
from bench.config import CONFIG_DIR
from bench.config.document import display_path
from bench.errors import BenchError, InputFileError
from sim.quarter_car import SIGNALS, QuarterCarParams
from sim.road_classes import ROAD_CLASSES
from sim.vibration import DEFAULT_CENTRES_S, DEFAULT_HALF_WIDTH_S, compare, uniform_trace

DEFAULT_VEHICLE = CONFIG_DIR / "vehicle" / "paper.toml"
# The paper's motor as it behaves on the bench (modelled ripple causes); the bare `paper`
# preset is the ideal dq model, whose steady torque has no ripple at all.
DEFAULT_MOTOR = CONFIG_DIR / "motor" / "paper-bench.toml"
COLUMNS = ("t_s", "torque_nm")


def read_torque_trace(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``(t_s, torque_nm)`` from a CSV with that header or an ``.npz`` with those keys; any
    problem is an :class:`InputFileError` naming the file."""
    if not path.exists():
        raise InputFileError(path, "no such torque file")
    if not path.is_file():
        raise InputFileError(path, "is not a file")
    t, te = _read_npz(path) if path.suffix.lower() == ".npz" else _read_csv(path)
    try:
        uniform_trace(t, te)
    except ValueError as exc:
        raise InputFileError(path, str(exc)) from None
    return t, te


def _read_npz(path: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in COLUMNS if k not in data.files]
            if missing:
                raise InputFileError(
                    path, f"missing array {missing[0]!r} (has: {', '.join(data.files) or 'none'})"
                )
            arrays = [np.asarray(data[k]) for k in COLUMNS]
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise InputFileError(path, f"not a readable .npz file ({exc})") from None
    for name, a in zip(COLUMNS, arrays, strict=True):
        if a.ndim != 1 or not np.issubdtype(a.dtype, np.number):
            raise InputFileError(path, f"{name!r} must be a 1-D numeric array")
    return arrays[0].astype(np.float64), arrays[1].astype(np.float64)


def _read_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError:
        raise InputFileError(path, "not a text CSV file") from None
    numbered = [(i + 1, ln) for i, ln in enumerate(lines) if ln.strip() and not ln.startswith("#")]
    if not numbered:
        raise InputFileError(path, "empty file, expected a header t_s,torque_nm")
    header = [h.strip() for h in numbered[0][1].split(",")]
    if not all(c in header for c in COLUMNS):
        raise InputFileError(
            path, f"line {numbered[0][0]}: header must name t_s and torque_nm, got {header}"
        )
    idx = [header.index(c) for c in COLUMNS]
    rows = []
    for number, line in numbered[1:]:
        cells = line.split(",")
        if len(cells) != len(header):
            raise InputFileError(
                path, f"line {number}: {len(cells)} columns, the header has {len(header)}"
            )
        try:
            rows.append([float(cells[i]) for i in idx])
        except ValueError:
            raise InputFileError(path, f"line {number}: not a number in {line.strip()!r}") from None
    if len(rows) < 2:
        raise InputFileError(path, f"a torque trace needs at least 2 samples, got {len(rows)}")
    data = np.array(rows)
    return data[:, 0], data[:, 1]


def _motor_torque(config: Any, duration: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The paper's step-load protocol on the motor model (imported only when used)."""
    from sim.step_load import simulate_step_load
    from sim.world import WorldParameters

    run = simulate_step_load(WorldParameters.from_config(config), duration_s=duration, seed=seed)
    return run["t_s"], run["te_nm"]


def _clip(
    path: Path, t: np.ndarray, te: np.ndarray, duration: float
) -> tuple[np.ndarray, np.ndarray]:
    span = float(t[-1] - t[0])
    if duration > span * (1 + 1e-9):
        raise InputFileError(path, f"covers {span:g} s, --duration asks for {duration:g} s")
    keep = t <= t[0] + duration * (1 + 1e-12)
    return t[keep], te[keep]


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{value:+.1f}"


def _print_report(report: dict[str, Any]) -> None:
    road, tq = report["road"], report["torque"]
    console.print(
        f"road class {road['class']} at {road['speed_m_s']:g} m/s (seed {road['seed']}, "
        f"RMS {road['rms_m'] * 1e3:.2f} mm), {report['duration_s']:g} s at "
        f"{1 / report['dt_s']:g} Hz; torque from {tq['source']}: mean {tq['mean_nm']:.1f} Nm"
        f"{', ripple only' if tq['ripple_only'] else ''}",
        markup=False,
    )
    centres = list(next(iter(report["signals"].values()))["peak_growth_pct"])
    table = Table(show_edge=False, pad_edge=False)
    for col in ("signal", "unit", "RMS without", "RMS with", "growth %",
                *(f"peak {c} s %" for c in centres)):
        table.add_column(col, justify="left" if col in ("signal", "unit") else "right")
    for name in SIGNALS:
        s = report["signals"][name]
        table.add_row(
            name, s["unit"], f"{s['rms_without']:.4g}", f"{s['rms_with']:.4g}",
            _pct(s["rms_growth_pct"]), *(_pct(s["peak_growth_pct"][c]) for c in centres),
        )
    console.print(table)
    rh, cf = report["road_holding"], report["comfort"]
    console.print(
        f"road holding: std(Ft)/static load {rh['without']['ft_std_over_static']:.3f} -> "
        f"{rh['with']['ft_std_over_static']:.3f}, wheel unloaded "
        f"{rh['without']['unloaded_fraction']:.1%} -> {rh['with']['unloaded_fraction']:.1%} "
        f"of the time (static load {rh['static_load_n']:.0f} N)",
        markup=False,
    )
    console.print(
        f"ride comfort (ISO 2631-1 Wk): a_w {cf['weighted_rms_without_m_s2']:.3f} -> "
        f"{cf['weighted_rms_with_m_s2']:.3f} m/s^2 ({_pct(cf['growth_pct'])} %)",
        markup=False,
    )
    modes = ", ".join(
        f"{m['frequency_hz']:.2f} Hz (zeta {m['damping_ratio']:.2f})"
        for m in report["vehicle"]["modes"]
    )
    console.print(f"modes: {modes}", markup=False)


@click.command()
@click.option("--road", "road", type=click.Choice(list(ROAD_CLASSES), case_sensitive=False),
              default="B", show_default=True, help="ISO 8608 road class.")
@click.option("--speed", type=SPEED_M_S, default=30.0,
              show_default=True, help="Vehicle speed in m/s.")
@click.option("--duration", type=DURATION_S, default=None,
              help="Seconds to simulate [default: 5 for the motor model, a file's whole span].")
@click.option("--seed", type=SEED, default=0, show_default=True,
              help="Seed of the road (and of the motor model's sensor noise).")
@click.option("--torque", "torque_file", type=click.Path(path_type=Path), default=None,
              help="Torque trace: CSV with header t_s,torque_nm, or .npz with those arrays "
                   "[default: the motor model's step-load run].")
@click.option("--motor", type=click.Path(path_type=Path), default=DEFAULT_MOTOR,
              show_default="configs/motor/paper-bench.toml",
              help="Motor config for the motor model.")
@click.option("--vehicle", type=click.Path(path_type=Path), default=DEFAULT_VEHICLE,
              show_default="configs/vehicle/paper.toml",
              help="Vehicle config (the [vehicle] table, Table 2).")
@click.option("--ripple-only", is_flag=True,
              help="Fe from the ripple alone (the torque minus its 50 ms moving mean).")
@click.option("--centre", "centres", type=float, multiple=True,
              help="Centre (s) of a peak-growth window, repeatable [default: 0.1 and 1.7].")
@click.option("--window", type=click.FloatRange(min=0, min_open=True),
              default=DEFAULT_HALF_WIDTH_S, show_default=True,
              help="Half width (s) of each peak-growth window.")
@set_option
@json_option
def vibration(
    road: str, speed: float, duration: float | None, seed: int, torque_file: Path | None,
    motor: Path, vehicle: Path, ripple_only: bool, centres: tuple[float, ...], window: float,
    overrides: tuple[str, ...], as_json: bool,
) -> None:
    """Run the quarter car (Table 2) on a seeded ISO 8608 road without and with the motor force
    Fe = Te / r, and print RMS and peak growth of Fn, Ft, z1'', z2'', z1', z2', z1, z2, road
    holding and ISO 2631-1 ride comfort (definitions in docs/vibration.md).

    A bad torque file or config exits 3.
    """
    paths = [vehicle] if torque_file is not None else [motor, vehicle]
    loaded = load(paths, overrides, require=("vehicle",))
    vehicle_table = loaded.config.vehicle
    assert vehicle_table is not None  # required by the load above
    params = QuarterCarParams.from_vehicle(vehicle_table)
    if torque_file is not None:
        t, te = read_torque_trace(torque_file)
        if duration is not None:
            t, te = _clip(torque_file, t, te, duration)
        source = display_path(torque_file)
    else:
        if loaded.config.motor is None:
            raise BenchError(f"{display_path(motor)}: no [motor] table for the motor model")
        t, te = _motor_torque(loaded.config, 5.0 if duration is None else duration, seed)
        source = f"the motor model ({display_path(motor)}, step-load)"
    try:
        report = compare(t, te, params, road=road.upper(), speed=speed, seed=seed,
                         ripple_only=ripple_only, centres=centres or DEFAULT_CENTRES_S,
                         half_width=window)
    except ValueError as exc:
        raise InputFileError(torque_file or "torque trace", str(exc)) from None
    report["torque"]["source"] = source
    if as_json:
        emit_json(report)
    else:
        _print_report(report)
