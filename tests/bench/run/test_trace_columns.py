"""The trace has the columns the protocol declares: efficiency-map declares its grid point and
its speed reference (``TRACE_COLUMNS``), its setpoints give them each tick and the loop fills
them in (a one-point map on the simulated hub72v bench, virtual clock); a setpoint that gives
other columns than its protocol declares ends the run as an error, safely."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bench.protocols import Trace
from bench.protocols.efficiency_map import EfficiencyMap
from bench.session.bench_run import execute

REPO = Path(__file__).resolve().parents[3]
HUB = REPO / "configs" / "bench" / "sim-hub72v.toml"
GRID = ("protocol.map_speeds_rad_s=[40.0, 60.0]", "protocol.map_torques_nm=[10.0]")


def test_the_loop_fills_the_columns_the_protocol_declares(tmp_path: Path,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    traces: list[Trace] = []
    metrics = EfficiencyMap.metrics

    def keep(self: EfficiencyMap, trace: Trace) -> dict[str, Any]:
        traces.append(trace)
        return metrics(self, trace)

    monkeypatch.setattr(EfficiencyMap, "metrics", keep)
    result, _ = execute("efficiency-map", config_path=HUB, out=tmp_path / "run", overrides=GRID)
    assert result.status == "success", result.reason
    trace = traces[0]
    assert set(trace.columns) == set(EfficiencyMap.TRACE_COLUMNS)
    index, speed = trace.column("point_index"), trace.column("speed_reference_rad_s")
    assert index.size == speed.size == trace.t_s.size == result.ticks
    assert set(np.unique(index)) == {0.0, 1.0}  # both points, in order
    assert np.all(np.diff(index) >= 0)
    # the speed reference ramps from 0 to each point's speed and holds it
    assert speed[0] < 40.0 and speed[index == 0].max() == pytest.approx(40.0)
    assert speed[-1] == pytest.approx(60.0)
    with pytest.raises(KeyError, match="point_index, speed_reference_rad_s"):
        trace.column("nope")
    measured = trace.measured()
    assert set(measured.columns) == set(trace.columns)
    assert measured.column("point_index").size == measured.t_s.size


def test_a_setpoint_without_the_declared_columns_is_an_error_ended_safely(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(EfficiencyMap, "TRACE_COLUMNS", ("point_index",))
    result, _ = execute("efficiency-map", config_path=HUB, out=tmp_path / "run", overrides=GRID)
    assert result.status == "abort"
    assert "gives 2 trace columns, its protocol declares 1 (point_index)" in result.reason
    assert result.safe_sequence.completed
