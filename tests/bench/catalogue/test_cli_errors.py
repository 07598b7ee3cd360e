"""Bad input to ``bench run``'s traceability options, ``bench runs`` and ``bench report``: one
line naming what is wrong, and the documented exit code (2 usage, 3 bad config or input)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from bench.catalogue import Catalogue
from tests.bench.catalogue.synthetic import entry
from tests.conftest import CliResult

REPO = Path(__file__).resolve().parents[3]
EXPIRED = ("--set", "bench.calibration.sensor.id=CAL-0042",
           "--set", "bench.calibration.sensor.due=2020-01-31")


def _one_line(result: CliResult, code: int, *needles: str) -> None:
    """One ``bench: error:`` line, or click's own usage error (its usage, then one
    ``Error:`` line)."""
    assert result.exit_code == code, (result.exit_code, result.stderr)
    assert "Traceback" not in result.stderr, result.stderr
    lines = [line for line in result.stderr.strip().splitlines()
             if line.startswith(("bench: error:", "Error:"))]
    assert len(lines) == 1, result.stderr
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


@pytest.fixture
def catalogue(tmp_path: Path) -> str:
    path = tmp_path / "catalogue.sqlite"
    with Catalogue(str(path)) as store:
        store.add_many([entry(i) for i in range(3)])
    return str(path)


def test_hardware_run_without_dut_is_a_usage_error(run_cli: Callable[..., CliResult],
                                                   tmp_path: Path) -> None:
    config = REPO / "configs" / "bench" / "hardware-example.toml"
    result = run_cli("run", "step-load", "--config", str(config), "--out", str(tmp_path / "r"))
    _one_line(result, 2, "--dut SERIAL is required on the hardware backend",
              "hardware-example.toml")
    assert not (tmp_path / "r").exists()
    empty = run_cli("run", "step-load", "--dut", " ", "--out", str(tmp_path / "r"))
    _one_line(empty, 2, "--dut: the serial number is empty")


def test_expired_calibration_refused_when_required(run_cli: Callable[..., CliResult],
                                                   tmp_path: Path) -> None:
    result = run_cli("run", "step-load", "--dut", "SN-1", "--out", str(tmp_path / "r"),
                     "--set", "bench.require_calibration=true", *EXPIRED)
    _one_line(result, 3, "bench.calibration.sensor.due", "CAL-0042 was due on 2020-01-31",
              "require_calibration = true")


def test_runs_list_bad_filters(run_cli: Callable[..., CliResult], catalogue: str) -> None:
    _one_line(run_cli("runs", "list", "--catalogue", catalogue, "--where", "speed_dip_rad_s",
                      "~", "3"), 2, "--where speed_dip_rad_s ~ 3", "operator must be one of")
    _one_line(run_cli("runs", "list", "--catalogue", catalogue, "--where", "speed_dip_rad_s",
                      "<", "fast"), 2, "'fast' is not a number")
    _one_line(run_cli("runs", "list", "--catalogue", catalogue, "--since", "last tuesday"), 2,
              "--since 'last tuesday': not a date")
    _one_line(run_cli("runs", "list", "--catalogue", catalogue, "--status", "great"), 2,
              "--status")


def test_runs_unknown_ids_and_missing_catalogue(run_cli: Callable[..., CliResult],
                                                catalogue: str, tmp_path: Path) -> None:
    _one_line(run_cli("runs", "show", "0000dead", "--catalogue", catalogue), 2,
              "run id '0000dead': no such run")
    _one_line(run_cli("runs", "compare", "0000dead", "--catalogue", catalogue), 2,
              "give two run ids or more")
    _one_line(run_cli("runs", "show", "abcd", "--catalogue", str(tmp_path / "none.sqlite")), 3,
              "--catalogue: no catalogue at")
    _one_line(run_cli("runs", "list", "--catalogue", "nope://x"), 3, "--catalogue")


def test_runs_list_reads_bench_catalogue(run_cli: Callable[..., CliResult], catalogue: str,
                                         monkeypatch: pytest.MonkeyPatch,
                                         tmp_path: Path) -> None:
    monkeypatch.setenv("BENCH_CATALOGUE", str(tmp_path / "missing.sqlite"))
    _one_line(run_cli("runs", "list"), 3, "BENCH_CATALOGUE: no catalogue at")
    monkeypatch.setenv("BENCH_CATALOGUE", catalogue)
    result = run_cli("runs", "list", "--limit", "2")
    assert result.exit_code == 0 and "2 run(s)" in result.stdout


def test_export_and_report_bad_input(run_cli: Callable[..., CliResult], catalogue: str,
                                     tmp_path: Path) -> None:
    one = entry(0)
    with Catalogue(catalogue) as store:
        store.add(one)
    _one_line(run_cli("runs", "export", one.id, "--format", "xlsx", "--out", str(tmp_path),
                      "--catalogue", catalogue), 2, "--format")
    _one_line(run_cli("runs", "export", one.id, "--format", "mdf4", "--out",
                      str(tmp_path / "x.mf4"), "--catalogue", catalogue), 3,
              "the run's recording is not on disk")
    _one_line(run_cli("report", str(tmp_path / "no-such-run")), 3,
              "no such run directory or recording")
    (tmp_path / "empty").mkdir()
    _one_line(run_cli("report", str(tmp_path / "empty")), 3, "no run here")
    _one_line(run_cli("runs", "scan", str(tmp_path / "nowhere")), 3, "not a directory")


def test_scan_indexes_a_study_and_skips_a_broken_summary(run_cli: Callable[..., CliResult],
                                                         tmp_path: Path) -> None:
    import json
    import shutil

    study = tmp_path / "runs" / "paper-readings"
    study.mkdir(parents=True)
    shutil.copy(REPO / "docs" / "studies" / "paper-readings" / "study.json", study)
    broken = tmp_path / "runs" / "broken"
    broken.mkdir()
    (broken / "run.mcap").write_bytes(b"not an mcap file")
    result = run_cli("runs", "scan", str(tmp_path / "runs"), "--json")
    assert result.exit_code == 0, result.stderr
    scanned = json.loads(result.stdout)
    assert scanned["indexed"] == 1 and len(scanned["skipped"]) == 1
    assert str(broken / "run.mcap") in scanned["skipped"][0]
    listed = run_cli("runs", "list", "--json", "--catalogue",
                     str(tmp_path / "runs" / "catalogue.sqlite"))
    row = json.loads(listed.stdout)[0]
    assert (row["kind"], row["protocol"], row["status"]) == ("study", "study:paper-readings",
                                                             "success")


def test_an_unreachable_catalogue_is_one_console_line_and_the_run_stands(
        run_cli: Callable[..., CliResult], tmp_path: Path) -> None:
    url = f"postgresql+psycopg://nobody@/x?host={tmp_path}"  # no server at that socket
    result = run_cli("run", "step-load", "--out", str(tmp_path / "r"), "--set",
                     f"catalogue.url={url}")
    assert result.exit_code == 0, result.stderr
    said = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(said) == 1 and said[0].startswith("not catalogued: "), result.stderr
