"""The ``bench`` command line. Each command lives in its own module of this package.

Exit codes (DESIGN.md §6): 0 success, 1 acceptance checks failed, 2 usage error,
3 bad config or input file, 4 run aborted by the safety supervisor.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import sys
import threading
from typing import NoReturn

import click

from bench.cli.lazy import LazyGroup
from bench.errors import BenchError, ExitCode

# Command name -> (module, attribute, short help). A module is imported only when its command runs.
COMMANDS: dict[str, tuple[str, str, str]] = {
    "run": ("bench.cli.run", "run", "Run a protocol (step-load, load-sweep, ramp, hold, ...)."),
    "check": ("bench.cli.check", "check", "Validate config files, report physical consistency."),
    "sim": ("bench.cli.sim", "sim", "The motor model alone, or the simulated bench on the wire."),
    "vibration": ("bench.cli.vibration", "vibration", "Quarter car on an ISO 8608 road."),
    "analyze": ("bench.cli.analyze", "analyze", "Step-load metrics and Fig. 4-6 plots of a run."),
    "view": ("bench.cli.view", "view", "Open a recording in Rerun, or save it as .rrd."),
    "replay": ("bench.cli.replay", "replay", "Replay a recorded torque into the quarter car."),
    "paper": ("bench.cli.paper", "paper", "Reproduce the paper end to end, with a report."),
    "reset": ("bench.cli.reset", "reset", "Clear latched load-controller alarms, drive faults."),
    "study": ("bench.cli.study", "study", "Parameter studies on Dask: axes, seeds, report."),
    "scan": ("bench.cli.scan", "scan_command", "Find the Modbus devices on an RS485 line."),
    "probe": ("bench.cli.probe", "probe_command", "Read a device's values through its profile."),
    "doctor": ("bench.cli.doctor", "doctor", "Check a bench's wiring before a run."),
    "runs": ("bench.cli.runs", "runs", "The run catalogue: list, show, compare, export, scan."),
    "report": ("bench.cli.report", "report", "A run as an HTML page (and JUnit XML)."),
    "fit": ("bench.cli.fit", "fit", "Identify motor, shaft and brake from recorded runs."),
}


@click.group(
    cls=LazyGroup,
    lazy_commands=COMMANDS,
    context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100},
)
@click.version_option(package_name="iwm-bench", prog_name="bench")
def cli() -> None:
    """In-wheel motor HIL bench: run the paper's step-load test on a real or simulated bench,
    record it to MCAP, view it in Rerun, analyse it, and replay it into the quarter-car model.

    Exit codes: 0 success, 1 acceptance checks failed, 2 usage error, 3 bad config or input file,
    4 run aborted by the safety supervisor.
    """


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``bench`` script: one error line and a documented exit code."""
    try:
        result = cli.main(args=argv, prog_name="bench", standalone_mode=False)
    except click.exceptions.Exit as exc:
        return int(exc.exit_code)
    except click.ClickException as exc:
        exc.show()
        return int(exc.exit_code)
    except click.exceptions.Abort:
        click.echo("bench: interrupted", err=True)
        return int(ExitCode.ABORTED)
    except BenchError as exc:
        click.echo(f"bench: error: {exc}", err=True)
        return int(exc.exit_code)
    # click returns the code of a ``ctx.exit(n)`` / ``Exit(n)`` when not in standalone mode
    return result if isinstance(result, int) else int(ExitCode.SUCCESS)


def entry() -> NoReturn:
    """The ``bench`` script and ``python -m bench``: :func:`main`, then the process ends without
    the interpreter's teardown. That teardown frees, one by one, every object numpy, numba,
    pandas, matplotlib and Dask made (0.3-0.9 s of CPU after a run or a study, measured on the
    2-core machine) when the OS frees the memory at once. Everything a normal exit does for the
    world outside is done first: the other threads are joined as the interpreter joins them,
    the atexit handlers run (Dask's, multiprocessing's, Rerun's, logging's), and the standard
    streams are flushed. Files and recordings are closed by the commands themselves. Under a
    profiler, a tracer or a debugger (``python -m cProfile -m bench``), the usual exit: they
    write their results after the program returns."""
    code = main()
    if sys.getprofile() is not None or sys.gettrace() is not None:
        sys.exit(code)
    threading._shutdown()  # type: ignore[attr-defined]  # what Py_Finalize calls first
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a closed pipe (``| head``): no more
            stream.flush()
    os._exit(code)


if __name__ == "__main__":
    entry()
