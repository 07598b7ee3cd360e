"""``bench probe``: read every value of a device profile from one unit, with the latency."""

from __future__ import annotations

import click

from bench.cli.common import emit_json, json_option
from bench.commissioning import probe
from bench.devices import load_device_profile
from bench.errors import ChecksFailed, ConfigError
from drivers.errors import PortError


def _show(value: float | None) -> str:
    if value is None:
        return "-"
    return f"{value:.6g}"


@click.command()
@click.option("--port", required=True, help="Serial port of the RS485 adapter.")
@click.option("--unit", type=click.IntRange(1, 247), required=True, help="Unit id.")
@click.option("--profile", "profile_ref", required=True,
              help="Device profile: a file, or a name in configs/devices/.")
@click.option("--baud", "baudrate", type=click.IntRange(min=1), default=115200,
              show_default=True, help="Baud rate.")
@click.option("--parity", type=click.Choice(["N", "E", "O"], case_sensitive=False),
              default="N", show_default=True, help="Parity.")
@click.option("--count", type=click.IntRange(1, 100_000), default=10, show_default=True,
              help="Read every value this many times.")
@click.option("--timeout", "timeout_s", type=click.FloatRange(min=0.001, max=10.0),
              default=0.1, show_default=True, help="Seconds to wait for each reply.")
@json_option
def probe_command(port: str, unit: int, profile_ref: str, baudrate: int, parity: str,
                  count: int, timeout_s: float, as_json: bool) -> None:
    """Read every value of PROFILE from one unit COUNT times: engineering values with units
    (enum names, set bits, a sentinel by its meaning), round-trip latency; exit 1 if any value
    could not be read or is not a valid value."""
    profile = load_device_profile(profile_ref, "--profile")
    try:
        result = probe(port, unit, profile, baudrate, parity.upper(), count, timeout_s)
    except PortError as exc:
        raise ConfigError("--port", None, str(exc)) from None
    report = result.as_json()
    if as_json:
        emit_json(report)
    else:
        stop = profile.device.stopbits or 1
        click.echo(f"{profile.name} at unit {unit} on {port}, {baudrate} baud 8{parity}{stop}, "
                   f"{count} read(s)")
        width = max(len(n) for n in profile.values)
        labels, bits = result.labels(), result.bits()
        for name, spec in profile.values.items():
            shown = (result.invalid[name] if name in result.invalid
                     else f"{_show(result.values[name])} {spec.unit}".rstrip())
            if name in labels:
                shown += f" ({labels[name]})"
            if name in bits:
                shown += " [" + " ".join(b for b, on in bits[name].items() if on) + "]"
            click.echo(f"  {name:<{width}}  {shown}".rstrip())
        if report["latency_p50_s"] is not None:
            click.echo(f"latency p50 {report['latency_p50_s'] * 1000:.2f} ms, "
                       f"max {report['latency_max_s'] * 1000:.2f} ms")
    if result.errors:
        first, message = next(iter(result.errors.items()))
        more = f" (and {len(result.errors) - 1} more value(s))" if len(result.errors) > 1 else ""
        raise ChecksFailed(f"{message}{more}" if first in message else f"{first}: {message}{more}")
