"""Options and console helpers shared by the commands (run directories and JSON files:
:mod:`bench.session.files`)."""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import click
from rich.console import Console

from bench.jsonable import jsonable
from bench.session.files import json_text

if TYPE_CHECKING:  # the configuration (and the emulators it names) only when a command loads it
    from bench.config import LoadedConfig

F = TypeVar("F", bound=Callable[..., Any])

console = Console(highlight=False)
err_console = Console(stderr=True, highlight=False)


class FiniteFloat(click.FloatRange):
    """A float option within bounds that also refuses nan and inf (usage error, exit 2)."""

    name = "finite float"

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> Any:
        number = super().convert(value, param, ctx)
        if not math.isfinite(number):
            self.fail(f"{value!r} is not a finite number.", param, ctx)
        return number


SEED = click.IntRange(min=0)  # numpy's generators take non-negative seeds
SPEED_M_S = FiniteFloat(min=0.0, min_open=True, max=100.0)  # vehicle speed
MAX_SIMULATED_S = 600.0  # 6 million samples at 10 kHz: about 1 GB of arrays per scenario
DURATION_S = FiniteFloat(min=0.0, min_open=True, max=MAX_SIMULATED_S)


def set_option(func: F) -> F:
    """``--set key.path=value`` (repeatable), validated like the file it overrides."""
    return click.option(
        "--set",
        "overrides",
        multiple=True,
        metavar="KEY=VALUE",
        help="Override a config value, e.g. --set motor.resistance_ohm=2.4 (repeatable).",
    )(func)


def _parse_view(ctx: click.Context, param: click.Parameter, value: str | None) -> Any:
    if value is None:
        return None
    from bench.viewer import ViewTarget  # rerun is imported only when a view is asked for

    try:
        return ViewTarget.parse(value)
    except ValueError as exc:
        raise click.BadParameter(str(exc), ctx=ctx, param=param) from None


def view_option(func: F) -> F:
    """``--view [spawn|serve|save:FILE.rrd]``: a live Rerun view; gives a ``ViewTarget`` or None.

    ``--view`` alone: the native viewer when a display exists, else the web viewer on 127.0.0.1.
    Open it with ``bench.viewer.live_view(target, ...)``.
    """
    return click.option(
        "--view",
        "view",
        is_flag=False,
        flag_value="auto",
        default=None,
        metavar="[spawn|serve|save:FILE.rrd]",
        callback=_parse_view,
        help="Live Rerun view: native viewer (spawn), web viewer on 127.0.0.1 (serve), or "
        "save:FILE.rrd. Alone: spawn when a display exists, else serve.",
    )(func)


def open_view(target: Any, *, sweep: bool = False) -> contextlib.AbstractContextManager[Any]:
    """Open a ``--view`` target for the duration of a run (``None``: no view, no rerun import).
    Yields a ``bench.viewer.LiveView`` (or None) whose ``sink(start_ns)`` feeds a Recorder;
    ``sweep``: with the efficiency map's sweep views (``bench.viewer.sweep``)."""
    if target is None:
        return contextlib.nullcontext()
    from bench.viewer import live_view  # rerun is imported only when a view is asked for

    return live_view(target, announce=err_console.print, sweep=sweep)


def json_option(func: F) -> F:
    """``--json``: print the result as one JSON object on stdout instead of a table."""
    return click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")(func)


def load(
    paths: Path | Sequence[Path], overrides: Iterable[str], require: Iterable[str] = ()
) -> LoadedConfig:
    """Load a configuration for a command (errors exit 3 through :func:`bench.cli.main`)."""
    from bench.config import load_config

    return load_config(paths, tuple(overrides), tuple(require))


def emit_json(obj: Any, *, one_line: bool = False) -> None:
    """Print ``obj`` as one JSON object (NaN and inf become null); ``one_line`` for a command
    that keeps running after it, so that a client can read the object as one line."""
    click.echo(json.dumps(jsonable(obj)) if one_line else json_text(obj))
