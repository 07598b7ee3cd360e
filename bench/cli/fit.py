"""``bench fit``: identify the motor, the shaft and the brake from recordings (docs/fit.md)."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from bench.cli.common import emit_json, json_option
from bench.errors import InputFileError
from bench.fit import fitted_preset, identify


@click.command("fit")
@click.argument("recordings", nargs=-1, required=True,
                type=click.Path(path_type=Path, dir_okay=False, exists=True))
@click.option("--out", type=click.Path(path_type=Path, dir_okay=False), required=True,
              help="The fitted motor + brake preset (TOML) to write.")
@json_option
def fit(recordings: tuple[Path, ...], out: Path, as_json: bool) -> None:
    """Identify flux linkage, inertia (total and the rotor's), viscous and Coulomb friction,
    the brake map and the torque-ripple orders, each with a 95 % confidence interval, from
    coast-down, brake-map and step-load recordings; write them as a preset. What the data
    cannot identify is reported as such. Exit 0, 2 usage error, 3 bad recording."""
    try:
        result = identify(list(recordings))
    except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:  # a fit that did not converge
        raise InputFileError(recordings[0], f"the fit failed: {exc}") from None
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(fitted_preset(result))
    if as_json:
        emit_json({**result.as_dict(), "preset": str(out)})
        return
    for name, e in result.estimates.items():
        low, high = e.ci95
        click.echo(f"  {name}: {e.value:.6g} {e.unit} (95 % CI {low:.6g} .. {high:.6g})")
    for row in result.ripple_orders:
        click.echo(f"  ripple order {row['mechanical_order']} mech ({row['electrical_order']:g} "
                   f"el, {row['frequency_hz']:.1f} Hz): {row['amplitude_nm']:.4g} Nm, phase "
                   f"{row['phase_rad']:.3f} rad")
    for name, why in result.unidentifiable.items():
        click.echo(f"  {name}: unidentifiable: {why}")
    click.echo(f"  preset: {out}")
