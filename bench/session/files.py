"""Where a run's files go: new run directories and JSON written the same way by every command."""

from __future__ import annotations

import contextlib
import json
import os
import time
from pathlib import Path
from typing import Any

from bench.errors import ConfigError
from bench.jsonable import jsonable

RUNS_DIR = Path("runs")


def json_text(obj: Any) -> str:
    """``obj`` as indented JSON (:func:`bench.jsonable.jsonable`: NaN and inf as null)."""
    return json.dumps(jsonable(obj), indent=2, sort_keys=False)


def write_summary(path: Path, summary: Any) -> str | None:
    """Write ``summary`` as JSON to ``path`` atomically (a temporary file beside it, then a
    rename: a reader never sees half a file). Returns None, or the one-line reason it could not
    be written (``no space left on device``, ``the run directory is gone``): the caller then
    shows the summary on the console, so no result is lost."""
    from bench.recording.durable_file import storage_fault_text  # (a light CLI imports this)

    partial = path.with_name(f".{path.name}.partial")
    try:
        with partial.open("w") as stream:
            stream.write(json_text(summary) + "\n")
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(partial, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            partial.unlink()
        return storage_fault_text(exc, path)
    return None


def refuse_existing_run(out: Path | None, guard: str | None = "run.mcap") -> None:
    """``--out DIR`` that already holds ``guard`` is refused (ConfigError, exit 3): cheap, so
    a command checks it before anything expensive starts."""
    if out is not None and guard is not None and (out / guard).exists():
        raise ConfigError(f"--out {out}", None, f"already holds a {guard}; choose another "
                          "directory")


def new_run_directory(out: Path | None, name: str, guard: str | None = "run.mcap") -> Path:
    """``--out DIR`` as given (refused when it already holds ``guard``, so no run is
    overwritten), else a new ``runs/<timestamp>-<name>`` below the working directory; created."""
    if out is not None:
        refuse_existing_run(out, guard)
        _make_directory(out, f"--out {out}")
        return out
    base = RUNS_DIR / f"{time.strftime('%Y%m%d-%H%M%S')}-{name}"
    path, n = base, 1
    # Created exclusively: of runs started in the same second (threads or processes), each
    # gets its own directory (``-2``, ``-3``, ...), never one another's.
    while not _make_directory(path, str(path), exclusive=True):
        n += 1
        path = base.with_name(f"{base.name}-{n}")
    return path


def _make_directory(path: Path, source: str, exclusive: bool = False) -> bool:
    """Create ``path`` (and its parents); False if ``exclusive`` and it exists already."""
    try:
        path.mkdir(parents=True, exist_ok=not exclusive)
    except FileExistsError:
        if exclusive:
            return False
        raise ConfigError(source, None, "cannot create the directory: it exists and is not a "
                          "directory") from None
    except OSError as exc:
        reason = exc.strerror or exc.__class__.__name__
        raise ConfigError(source, None, f"cannot create the directory: {reason}") from None
    return True
