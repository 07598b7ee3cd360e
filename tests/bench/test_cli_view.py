"""``bench view`` and ``--view``: MCAP to .rrd with the same series, the web viewer on
127.0.0.1, and the option's parsing."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import click
import numpy as np
import pyarrow as pa
import pytest
from click.testing import CliRunner
from rerun.chunk import RrdReader

from bench.cli import main
from bench.cli.common import view_option
from bench.recording import Recorder, RunInfo, read_recording
from bench.viewer import ViewTarget
from tests.processes import Child


@pytest.fixture(scope="module")
def run_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("view") / "run.mcap"
    with Recorder(path, run=RunInfo(protocol="step-load", start_time_ns=10**18)) as rec:
        for tick in range(200):
            t = tick * 0.01
            block = t + np.arange(100) * 1e-4
            rec.write("/sim/motor", block, omega_rad_s=100 + np.sin(block), te_nm=block * 3)
            rec.write("/bench/sensor", t, torque_nm=t * 2, speed_rad_s=100 - t)
        rec.event(1.0, "info", "load step")
    return path


def rrd_series(path: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        if "Scalars:scalars" in batch.schema.names:
            t = batch.column("bench_time").cast(pa.int64()).to_numpy() / 1e9
            v = batch.column("Scalars:scalars").flatten().to_numpy()
            parts.setdefault(chunk.entity_path, []).append((t, v))
    out = {}
    for entity, pieces in parts.items():
        t = np.concatenate([p[0] for p in pieces])
        v = np.concatenate([p[1] for p in pieces])
        order = np.argsort(t, kind="stable")
        out[entity] = (t[order], v[order])
    return out


def test_view_save_writes_the_recorded_series_to_rrd(
    run_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run.rrd"
    assert main(["view", str(run_file), "--save", str(out)]) == 0
    assert "20200 samples on 2 topics" in capsys.readouterr().out
    reader = RrdReader(out)
    assert reader.recordings() and reader.blueprints()
    series = rrd_series(out)
    recording = read_recording(run_file)
    for topic, columns in recording.topics.items():
        for name, values in columns.items():
            if name == "t_s":
                continue
            t, v = series[f"{topic}/{name}"]
            np.testing.assert_allclose(t, columns["t_s"], atol=1e-9)
            np.testing.assert_array_equal(v, values, err_msg=f"{topic}/{name}")


def test_view_of_a_bad_file_is_exit_3(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_text("hello")
    assert main(["view", str(bad), "--save", str(tmp_path / "x.rrd")]) == 3
    err = capsys.readouterr().err
    assert err.startswith("bench: error: ") and "not an MCAP file" in err


def _free_port_is_closed(port: int) -> bool:
    with socket.socket() as probe:
        return probe.connect_ex(("127.0.0.1", port)) != 0


# Deadlines that only wait for the child (generous: they cost time only when it is broken). On
# this shared 2-core VM at load 10-14, `bench view` took up to 49 s to print its URL (imports, the
# recording, the rerun server) and up to 17 s to exit after Ctrl-C; its exit may take by design
# 10 s to flush the stream and 5 s to stop the rerun server before the interpreter's teardown, so
# the 20 s this test used to allow was within reach of a busy machine.
VIEW_START_TIMEOUT_S = 180.0
VIEW_PAGE_TIMEOUT_S = 60.0
VIEW_EXIT_TIMEOUT_S = 120.0


@pytest.mark.timeout(VIEW_START_TIMEOUT_S + VIEW_PAGE_TIMEOUT_S + VIEW_EXIT_TIMEOUT_S + 60)
def test_view_serve_hosts_the_web_viewer_on_localhost_until_ctrl_c(run_file: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    child = Child([sys.executable, "-m", "bench", "view", str(run_file)], name="bench view",
                  env=env)
    try:
        line = child.next_line(VIEW_START_TIMEOUT_S, "no first line (the web viewer's URL)")
        pattern = r"(http://127\.0\.0\.1:(\d+)/\?url=rerun%2Bhttp%3A%2F%2F127\.0\.0\.1%3A(\d+)%2Fproxy)"
        match = re.search(pattern, line)
        assert match, (line, child.stderr)
        url, web_port, grpc_port = match.group(1), int(match.group(2)), int(match.group(3))
        page = urllib.request.urlopen(url, timeout=VIEW_PAGE_TIMEOUT_S).read()
        assert b"<html" in page.lower()
        # both servers listen on the loopback address only
        listening = subprocess.run(["ss", "-ltn"], capture_output=True, text=True,
                                   timeout=60).stdout
        for port in (web_port, grpc_port):
            addresses = re.findall(rf"(\S+):{port}\s", listening)
            assert addresses and set(addresses) == {"127.0.0.1"}, addresses
        time.sleep(0.5)
        child.process.send_signal(signal.SIGINT)
        assert child.wait(VIEW_EXIT_TIMEOUT_S, "Ctrl-C did not end it") == 0, child.stderr
        assert _free_port_is_closed(web_port) and _free_port_is_closed(grpc_port)
    finally:
        child.stop()


@click.command()
@view_option
def _probe(view: ViewTarget | None) -> None:
    click.echo(repr(view))


@pytest.mark.parametrize(
    ("args", "display", "expected"),
    [
        ([], None, "None"),
        (["--view"], None, "ViewTarget(kind='serve', path=None)"),
        (["--view"], ":0", "ViewTarget(kind='spawn', path=None)"),
        (["--view", "serve"], ":0", "ViewTarget(kind='serve', path=None)"),
        (["--view=spawn"], None, "ViewTarget(kind='spawn', path=None)"),
        (["--view", "save:a.rrd"], None, "ViewTarget(kind='save', path=PosixPath('a.rrd'))"),
    ],
)
def test_view_option_parses_targets(
    monkeypatch: pytest.MonkeyPatch, args: list[str], display: str | None, expected: str
) -> None:
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if display is None:
        monkeypatch.delenv("DISPLAY", raising=False)
    else:
        monkeypatch.setenv("DISPLAY", display)
    result = CliRunner().invoke(_probe, args)
    assert result.exit_code == 0, result.output
    assert result.output.strip() == expected


@pytest.mark.parametrize("value", ["web", "save:", "spawn:x"])
def test_view_option_rejects_unknown_targets_with_exit_2(value: str) -> None:
    result = CliRunner().invoke(_probe, ["--view", value])
    assert result.exit_code == 2
    assert "spawn, serve, save:FILE.rrd" in result.output


def rrd_series_names(path: Path) -> dict[str, str]:
    names: dict[str, str] = {}
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        column = next((n for n in batch.schema.names if n.endswith("SeriesLines:names")), None)
        if column is not None:
            names[chunk.entity_path] = batch.column(column).flatten().to_pylist()[0]
    return names


def test_series_are_named_by_their_source(run_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "named.rrd"
    assert main(["view", str(run_file), "--save", str(out)]) == 0
    names = rrd_series_names(out)
    assert names["/bench/sensor/speed_rad_s"] == "sensor: speed_rad_s"
    assert names["/sim/motor/omega_rad_s"] == "ground truth: omega_rad_s"
    assert names["/sim/motor/te_nm"] == "ground truth: te_nm"


def test_every_line_of_a_shipped_panel_has_its_own_legend_entry() -> None:
    from bench.recording.topics import series_name
    from bench.viewer.blueprint import bench_views

    for view in bench_views():
        contents = [str(c).removeprefix("+ ") for c in view.contents]  # type: ignore[attr-defined]
        names = [series_name(*entity.rsplit("/", 1)) for entity in contents]
        assert len(set(names)) == len(names), (view.name, names)
    assert series_name("/bench/motor", "speed_rad_s") == "drive: speed_rad_s"
    assert series_name("/bench/control", "speed_reference_rad_s").startswith("reference: ")
