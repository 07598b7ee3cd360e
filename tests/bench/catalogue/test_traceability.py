"""``bench.traceability``: the git state of a config's directory (a real repository made by
git), the operator and the calibration verdicts, and a catalogue that cannot be written."""

from __future__ import annotations

import json
import subprocess
import warnings
from datetime import date
from pathlib import Path

from bench.config import load_config, protocol_config_path
from bench.config.loading import DEFAULT_BENCH_CONFIG
from bench.session.indexing import catalogue_run
from bench.traceability import git_state, resolve


def _git(repo: Path, *args: str) -> None:
    subprocess.run(["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t", *args],
                   check=True, capture_output=True)


def test_git_state_of_a_config_directory(tmp_path: Path) -> None:
    assert git_state(tmp_path) == (None, None)  # not in a repository
    (tmp_path / "bench.toml").write_text("[bench]\n")
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "add", ".")
    _git(tmp_path, "commit", "-qm", "configs")
    head = subprocess.run(["git", "-C", str(tmp_path), "rev-parse", "HEAD"], check=True,
                          capture_output=True, text=True).stdout.strip()
    assert git_state(tmp_path) == (head, False)
    (tmp_path / "bench.toml").write_text("[bench]\nname = 'x'\n")
    assert git_state(tmp_path) == (head, True)


def test_resolve_calibrations_and_defaults() -> None:
    loaded = load_config([DEFAULT_BENCH_CONFIG, protocol_config_path("step-load")], (
        "bench.calibration.sensor.id=S-1", "bench.calibration.sensor.due=2027-01-01",
        "bench.calibration.drive.id=D-1", "bench.calibration.drive.due=2026-06-30",
        "bench.dut_serial=FIXED-1"), ("bench",))
    trace = resolve(loaded, DEFAULT_BENCH_CONFIG, dut=None, operator=None, source="sim.toml",
                    today=date(2026, 12, 1))
    assert trace.dut_serial == "FIXED-1" and trace.operator  # the fixed DUT, the OS user
    assert [(c.instrument, c.expired) for c in trace.calibrations] == [("sensor", False),
                                                                       ("drive", True)]
    assert trace.warnings == ["sim.toml: bench.calibration.drive.due: the drive's calibration "
                              "D-1 was due on 2026-06-30"]
    assert json.loads(trace.metadata()["calibrations"])[1]["id"] == "D-1"
    other = resolve(loaded, DEFAULT_BENCH_CONFIG, dut="SN-9", operator="bob", source="sim.toml")
    assert (other.dut_serial, other.operator) == ("SN-9", "bob")
    assert other.run_id != trace.run_id and other.config_sha256 == trace.config_sha256


def test_an_unwritable_catalogue_does_not_fail_the_run(tmp_path: Path) -> None:
    summary: dict = {"protocol": "step-load", "status": "success", "traceability": {}}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # said once, by the summary's key, not by a warning too
        catalogue_run(tmp_path, summary, {"start_time_ns": "1"},
                      f"postgresql+psycopg://nobody@/x?host={tmp_path}")
    written = json.loads((tmp_path / "summary.json").read_text())
    assert "catalogue_error" in written and "[catalogue] url" in written["catalogue_error"]
