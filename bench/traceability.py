"""What a run records of where it came from: the device under test, the operator, the bench, the
instruments' calibrations, the software and the configuration (``docs/catalogue.md``).

:func:`resolve` is called before a run starts (a missing ``--dut`` on hardware is exit 2, a
calibration past its due date exit 3 when ``[bench] require_calibration``); its
:class:`Traceability` goes into the MCAP ``run`` record (:meth:`Traceability.metadata`) and into
``summary.json`` (``traceability``, :meth:`Traceability.as_dict`).
"""

from __future__ import annotations

import getpass
import hashlib
import json
import socket
import subprocess
import uuid
from dataclasses import asdict, dataclass, field
from datetime import date
from pathlib import Path
from typing import Any

from bench.config import LoadedConfig
from bench.errors import ConfigError, UsageError
from bench.instruments import ROSTER
from bench.recording.run_info import software_version

GIT_TIMEOUT_S = 5.0


@dataclass(frozen=True)
class InstrumentCalibration:
    """One instrument's calibration as recorded: its certificate id, due date, and whether that
    date had passed when the run started."""

    instrument: str
    id: str
    due: str  # ISO date
    expired: bool


@dataclass(frozen=True)
class Traceability:
    """The traceability fields of one run (every value JSON-able)."""

    run_id: str
    dut_serial: str | None
    dut_model: str
    operator: str
    bench_id: str
    software_version: str
    config_sha256: str
    config_git_commit: str | None
    config_git_dirty: bool | None
    calibrations: list[InstrumentCalibration] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        """``summary.json``'s ``traceability`` object (without the warnings)."""
        record = asdict(self)
        record.pop("warnings")
        return record

    def metadata(self) -> dict[str, str]:
        """The string pairs added to the MCAP ``run`` record (``calibrations`` as JSON)."""
        return {
            "run_id": self.run_id,
            "dut_serial": self.dut_serial or "",
            "dut_model": self.dut_model,
            "operator": self.operator,
            "bench_id": self.bench_id,
            "config_sha256": self.config_sha256,
            "config_git_commit": self.config_git_commit or "",
            "config_git_dirty": "" if self.config_git_dirty is None
            else str(self.config_git_dirty).lower(),
            "calibrations": json.dumps([asdict(c) for c in self.calibrations]),
        }


def default_operator() -> str:
    """The OS user running the command (``unknown`` when it has none)."""
    try:
        return getpass.getuser()
    except (KeyError, OSError):
        return "unknown"


def resolve(loaded: LoadedConfig, config_path: Path, *, dut: str | None, operator: str | None,
            source: str, today: date | None = None) -> Traceability:
    """The traceability of a run about to start on ``loaded`` (the bench config at
    ``config_path``, named ``source`` in errors). Raises ``UsageError`` (exit 2) for a hardware
    run with no DUT, ``ConfigError`` (exit 3) for an expired calibration under
    ``require_calibration``; an expired one otherwise is a warning."""
    bench = loaded.config.bench
    assert bench is not None
    if dut is not None and not dut.strip():
        raise UsageError("--dut: the serial number is empty")
    serial = dut if dut is not None else bench.dut_serial
    if serial is None and bench.backend == "hardware":
        raise UsageError(f"--dut SERIAL is required on the hardware backend ({source} names no "
                         "fixed [bench] dut_serial)")
    today = today or date.today()
    calibrations, warnings = [], []
    for instrument in (role.key for role in ROSTER):
        cal = getattr(bench.calibration, instrument, None)  # a role may have no key there
        if cal is None:
            continue
        expired = cal.due < today
        calibrations.append(InstrumentCalibration(instrument, cal.id, cal.due.isoformat(),
                                                  expired))
        if expired:
            message = (f"the {instrument}'s calibration {cal.id} was due on "
                       f"{cal.due.isoformat()}")
            key = f"bench.calibration.{instrument}.due"
            if bench.require_calibration:
                raise ConfigError(source, key, f"{message} (require_calibration = true)")
            warnings.append(f"{source}: {key}: {message}")
    commit, dirty = git_state(config_path.parent)
    return Traceability(
        run_id=str(uuid.uuid4()),
        dut_serial=serial,
        dut_model=bench.dut_model,
        operator=operator if operator else default_operator(),
        bench_id=bench.id or bench.name or socket.gethostname(),
        software_version=software_version(),
        config_sha256=hashlib.sha256(loaded.toml_text.encode()).hexdigest(),
        config_git_commit=commit,
        config_git_dirty=dirty,
        calibrations=calibrations,
        warnings=warnings,
    )


def git_state(directory: Path) -> tuple[str | None, bool | None]:
    """The commit checked out where ``directory`` is and whether ``directory`` has changes
    (uncommitted or untracked files); ``(None, None)`` outside a repository or without git."""
    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", "-C", str(directory), *args], capture_output=True,
                                  text=True, timeout=GIT_TIMEOUT_S, check=False)
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout if done.returncode == 0 else None

    if not directory.is_dir():
        return None, None
    commit = git("rev-parse", "HEAD")
    if commit is None:
        return None, None
    status = git("status", "--porcelain", "--", ".")
    return commit.strip(), None if status is None else bool(status.strip())
