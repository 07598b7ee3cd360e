"""``bench runs`` and ``bench report`` on real runs of the simulated bench (two short step-loads
with ``--dut``, run once for the module, virtual clock) and on a recording killed with SIGKILL.

The traceability is checked where it is written (summary.json, the MCAP ``run`` record read by
the independent ``mcap`` reader) and where it is found (``bench runs list --dut ... --json``);
the MDF4 export is read back by asammdf, the Parquet export by pyarrow.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from PIL import Image

from bench.catalogue.export import unit_of
from bench.cli import main
from bench.recording.reader import read_recording
from tests.conftest import CliResult

REPO = Path(__file__).resolve().parents[3]
SHORT = ("--set", "protocol.duration_s=3.5")  # the load step at 1.5 s, checked over [2.5, 3.5]
EXPIRED = ("--set", "bench.calibration.sensor.id=CAL-0042",
           "--set", "bench.calibration.sensor.due=2020-01-31")


@dataclass
class Runs:
    base: Path
    a: Path
    b: Path

    @property
    def catalogue(self) -> Path:
        return self.base / "catalogue.sqlite"

    def summary(self, run: Path) -> dict:
        return json.loads((run / "summary.json").read_text())


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Runs]:
    base = tmp_path_factory.mktemp("catalogued")
    saved = os.environ.pop("BENCH_CATALOGUE", None)
    try:
        code_a = main(["run", "step-load", "--out", str(base / "a"), "--dut", "SN-A",
                       "--operator", "alice", "--set", "bench.id=bench-7", *SHORT, *EXPIRED,
                       "--json"])
        code_b = main(["run", "step-load", "--out", str(base / "b"), "--dut", "SN-B", *SHORT,
                       "--json"])
        assert (code_a, code_b) == (0, 0)
        yield Runs(base, base / "a", base / "b")
    finally:
        if saved is not None:
            os.environ["BENCH_CATALOGUE"] = saved


def _json(result: CliResult) -> object:
    assert result.exit_code == 0, result.stderr
    return json.loads(result.stdout)


def test_list_by_dut_finds_exactly_that_run_with_its_traceability(
        runs: Runs, run_cli: Callable[..., CliResult]) -> None:
    found = _json(run_cli("runs", "list", "--dut", "SN-A", "--json",
                          "--catalogue", str(runs.catalogue)))
    assert isinstance(found, list) and len(found) == 1
    row = found[0]
    summary = runs.summary(runs.a)
    trace = summary["traceability"]
    assert row["id"] == trace["run_id"] and row["status"] == summary["status"] == "success"
    assert (row["dut_serial"], row["operator"], row["bench_id"]) == ("SN-A", "alice", "bench-7")
    assert row["dut_model"] == "paper PMSM (simulated)"
    assert row["calibrations"] == [{"instrument": "sensor", "id": "CAL-0042",
                                    "due": "2020-01-31", "expired": True}]
    commit = subprocess.run(["git", "-C", str(REPO / "configs"), "rev-parse", "HEAD"],
                            capture_output=True, text=True, check=True).stdout.strip()
    assert row["config_git_commit"] == commit and isinstance(row["config_git_dirty"], bool)
    with (runs.a / "run.mcap").open("rb") as stream:  # the independent reader
        meta = {m.name: dict(m.metadata) for m in make_reader(stream).iter_metadata()}["run"]
    assert row["config_sha256"] == hashlib.sha256(meta["config_toml"].encode()).hexdigest()
    for key in ("run_id", "dut_serial", "dut_model", "operator", "bench_id", "config_sha256",
                "config_git_commit"):
        assert meta[key] == str(trace[key]) == str(row[key if key != "run_id" else "id"])
    assert meta["software_version"] == trace["software_version"] == row["software_version"]
    assert json.loads(meta["calibrations"]) == row["calibrations"]
    events = read_recording(runs.a / "run.mcap").events
    assert any("CAL-0042 was due on 2020-01-31" in e.message and e.level == "warning"
               for e in events)
    both = _json(run_cli("runs", "list", "--protocol", "step-load", "--json",
                         "--catalogue", str(runs.catalogue)))
    assert [r["dut_serial"] for r in both] == ["SN-B", "SN-A"]  # newest first
    assert _json(run_cli("runs", "list", "--bench", "bench-7", "--where",
                         "loaded.torque_mean_nm", ">", "90", "--json",
                         "--catalogue", str(runs.catalogue))) == found


def test_show_and_compare(runs: Runs, run_cli: Callable[..., CliResult],
                          tmp_path: Path) -> None:
    a = runs.summary(runs.a)["traceability"]["run_id"]
    b = runs.summary(runs.b)["traceability"]["run_id"]
    shown = _json(run_cli("runs", "show", a[:6], "--json", "--catalogue", str(runs.catalogue)))
    assert isinstance(shown, dict) and shown["id"] == a
    assert shown["metrics"]["loaded.torque_mean_nm"] == pytest.approx(
        runs.summary(runs.a)["metrics"]["loaded"]["torque_mean_nm"])
    plot = tmp_path / "overlay.png"
    table = _json(run_cli("runs", "compare", a, b, "--plot", str(plot), "--json",
                          "--catalogue", str(runs.catalogue)))
    assert isinstance(table, dict) and table["runs"] == [a, b]
    assert table["fields"]["dut_serial"] == ["SN-A", "SN-B"]
    assert len(table["metrics"]["loaded.torque_mean_nm"]) == 2
    with Image.open(plot) as image:
        assert image.size == (1600, 900)
        assert len(set(np.asarray(image.convert("L")).ravel().tolist())) > 10  # not blank


def test_export_mdf4_is_read_back_by_asammdf(runs: Runs, run_cli: Callable[..., CliResult],
                                             tmp_path: Path) -> None:
    from asammdf import MDF

    a = runs.summary(runs.a)["traceability"]["run_id"]
    out = tmp_path / "run.mf4"
    result = run_cli("runs", "export", a[:8], "--format", "mdf4", "--out", str(out),
                     "--catalogue", str(runs.catalogue))
    assert result.exit_code == 0, result.stderr
    recording = read_recording(runs.a / "run.mcap")
    mdf = MDF(out)
    try:
        groups = {group.channel_group.comment: index for index, group in enumerate(mdf.groups)}
        assert set(groups) == set(recording.topics)
        for topic, columns in recording.topics.items():
            for name, values in columns.items():
                if name == "t_s":
                    continue
                signal = mdf.get(name, group=groups[topic])
                assert len(signal.samples) == len(values), (topic, name)
                np.testing.assert_array_equal(signal.samples, values)
                np.testing.assert_array_equal(signal.timestamps, columns["t_s"])
                assert signal.unit == unit_of(name), (topic, name)
    finally:
        mdf.close()
    assert unit_of("torque_nm") == "Nm" and unit_of("speed_rad_s") == "rad/s"


def test_export_csv_and_parquet_with_units(runs: Runs, run_cli: Callable[..., CliResult],
                                           tmp_path: Path) -> None:
    import pyarrow.parquet as pq

    a = runs.summary(runs.a)["traceability"]["run_id"]
    sensor = read_recording(runs.a / "run.mcap")["/bench/sensor"]
    for fmt in ("csv", "parquet"):
        result = run_cli("runs", "export", a, "--format", fmt, "--out", str(tmp_path / fmt),
                         "--catalogue", str(runs.catalogue))
        assert result.exit_code == 0, result.stderr
    with (tmp_path / "csv" / "bench_sensor.csv").open() as stream:
        rows = list(csv.reader(stream))
    assert rows[0][:3] == ["t_s [s]", "torque_nm [Nm]", "speed_rad_s [rad/s]"]
    assert len(rows) - 1 == len(sensor["t_s"])
    np.testing.assert_allclose([float(r[1]) for r in rows[1:]], sensor["torque_nm"])
    table = pq.read_table(tmp_path / "parquet" / "bench_sensor.parquet")
    assert table.schema.field("torque_nm").metadata == {b"unit": b"Nm"}
    np.testing.assert_array_equal(table.column("torque_nm").to_numpy(), sensor["torque_nm"])


def test_report_html_and_junit(runs: Runs, run_cli: Callable[..., CliResult],
                               tmp_path: Path) -> None:
    junit = tmp_path / "junit.xml"
    page = tmp_path / "report.html"
    result = run_cli("report", str(runs.a), "--out", str(page), "--junit", str(junit))
    assert result.exit_code == 0, result.stderr
    text = page.read_text()
    summary = runs.summary(runs.a)
    for needle in ("SN-A", "alice", "bench-7", "CAL-0042", "loaded_torque_mean",
                   'src="data:image/png;base64,', "Bus statistics", "run ended: success"):
        assert needle in text, needle
    assert "http://" not in text and "https://" not in text  # self-contained
    suite = ET.parse(junit).getroot().find("testsuite")
    assert suite is not None
    cases = suite.findall("testcase")
    assert [c.get("name") for c in cases] == ["run", *[c["name"] for c in summary["acceptance"]]]
    assert suite.get("failures") == "0" and all(c.find("failure") is None for c in cases)


def test_a_recording_killed_with_sigkill_is_scanned_as_interrupted(
        runs: Runs, run_cli: Callable[..., CliResult]) -> None:
    killed = runs.base / "killed"
    env = {k: v for k, v in os.environ.items() if k != "BENCH_CATALOGUE"}
    child = subprocess.Popen([sys.executable, "-m", "bench", "run", "hold", "--out", str(killed),
                              "--dut", "SN-K", "--set", "protocol.duration_s=600", "--json"],
                             cwd=REPO, env=env, stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and child.poll() is None:
            mcap = killed / "run.mcap"
            if mcap.exists() and mcap.stat().st_size > 2_500_000:  # about 2 s of bench time flushed
                break
            time.sleep(0.1)
        assert child.poll() is None, child.stderr.read() if child.stderr else ""
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
    assert not (killed / "summary.json").exists()
    scanned = _json(run_cli("runs", "scan", str(runs.base), "--json"))
    assert isinstance(scanned, dict) and scanned["indexed"] == 3
    assert scanned["by_status"] == {"success": 2, "interrupted": 1}
    listed = _json(run_cli("runs", "list", "--status", "interrupted", "--json",
                           "--catalogue", str(runs.catalogue)))
    assert isinstance(listed, list) and len(listed) == 1
    assert listed[0]["dut_serial"] == "SN-K" and listed[0]["protocol"] == "hold"
    assert listed[0]["duration_s"] > 1.0
    everything = _json(run_cli("runs", "list", "--json", "--catalogue", str(runs.catalogue)))
    assert isinstance(everything, list) and len(everything) == 3  # a re-scan adds no duplicate
    recovered = read_recording(killed / "run.mcap", warn=False)
    sensor = recovered["/bench/sensor"]
    assert recovered.status == "incomplete" and sensor["t_s"].size > 100
    assert np.all(np.diff(sensor["t_s"]) > 0)
    assert float(np.median(sensor["speed_rad_s"][-50:])) == pytest.approx(100.0, abs=3.0)
    page = run_cli("report", str(killed), "--out", str(runs.base / "killed.html"),
                   "--junit", str(runs.base / "killed.xml"))
    assert page.exit_code == 0, page.stderr
    assert "interrupted" in (runs.base / "killed.html").read_text()
    run_case = ET.parse(runs.base / "killed.xml").getroot().find("testsuite/testcase")
    assert run_case is not None and run_case.get("name") == "run"
    failure = run_case.find("failure")
    assert failure is not None and failure.get("type") == "interrupted"


def test_the_same_runs_on_postgresql(runs: Runs, run_cli: Callable[..., CliResult],
                                     postgres_server_url: str) -> None:
    """The module's runs scanned into a database of a real PostgreSQL server: found there by
    ``--dut`` exactly as in their SQLite catalogue, with the same traceability."""
    from tests.postgres import new_database

    url = new_database(postgres_server_url)
    scanned = _json(run_cli("runs", "scan", str(runs.a), "--catalogue", url, "--json"))
    assert isinstance(scanned, dict) and scanned["indexed"] == 1
    on_pg = _json(run_cli("runs", "list", "--dut", "SN-A", "--json", "--catalogue", url))
    on_sqlite = _json(run_cli("runs", "list", "--dut", "SN-A", "--json",
                              "--catalogue", str(runs.catalogue)))
    assert isinstance(on_pg, list) and isinstance(on_sqlite, list) and len(on_pg) == 1
    volatile = {"indexed_at_ns"}
    assert {k: v for k, v in on_pg[0].items() if k not in volatile} == \
        {k: v for k, v in on_sqlite[0].items() if k not in volatile}
