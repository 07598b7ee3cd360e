"""Replay a recorded torque into the quarter car: both scenarios, the metrics, the files.

``Fe = Te / r`` from the recording's torque (sensor or ground truth) drives the quarter car
"with ripple"; the same car on the same seeded ISO 8608 road without ``Fe`` is "without ripple"
(the paper's §6.2). The physics and the metrics are ``sim.vibration``'s; this module chooses the
time grid, reads the recording and writes ``replay.mcap``, ``replay.json`` and the figures.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import tomli_w

from bench.errors import InputFileError, RunAborted
from bench.instruments import SENSOR_SCHEMA
from bench.jsonable import write_json
from bench.recording import RunInfo, read_recording
from bench.recording.durable_file import storage_fault_text
from bench.recording.topics import SENSOR_SAMPLES
from bench.replay.figures import plot_vibration_figures
from bench.replay.mcap_out import DISPLAY_GAIN, write_replay_mcap
from bench.replay.sampling import undersampling_warning
from bench.replay.torque import (
    MEASURED,
    TorqueSource,
    TorqueTrace,
    default_torque_source,
    recorded_torque,
    vehicle_for_replay,
)
from sim.quarter_car import QuarterCarParams, uniform_step
from sim.road_classes import road_class
from sim.vibration import (
    DEFAULT_CENTRES_S,
    DEFAULT_HALF_WIDTH_S,
    RoadSpec,
    Scenarios,
    metrics,
    resample_uniform,
    run_scenarios,
)

MAX_STEP_S = 1e-3  # a coarser torque record (e.g. the 100 Hz sensor) is interpolated to this
MCAP_NAME = "replay.mcap"
JSON_NAME = "replay.json"

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ReplayOptions:
    """What to replay into: the road, which torque, and the peak-growth windows."""

    road_class: str = "B"
    speed_m_s: float = 30.0
    seed: int = 0
    torque: TorqueSource | None = None  # None: the sensor, else /sim/motor (a pure-model run)
    ripple_only: bool = False  # Fe from sim.vibration.torque_ripple (the paper uses the full Te)
    centres_s: tuple[float, ...] = DEFAULT_CENTRES_S
    half_width_s: float = DEFAULT_HALF_WIDTH_S
    max_step_s: float = MAX_STEP_S

    def __post_init__(self) -> None:
        road_class(self.road_class)  # ValueError for a class outside A-H
        if not (math.isfinite(self.speed_m_s) and self.speed_m_s > 0):
            raise ValueError(f"speed must be positive, got {self.speed_m_s}")
        if not self.max_step_s > 0:
            raise ValueError("max_step_s must be positive")


@dataclass
class ReplayResult:
    """The replay's summary (the content of ``replay.json``), the scenarios and the files."""

    summary: dict[str, Any]
    scenarios: Scenarios
    trace: TorqueTrace
    out_dir: Path | None = None
    files: dict[str, Path] = field(default_factory=dict)


def replay_grid(trace: TorqueTrace, max_step_s: float = MAX_STEP_S) -> tuple[FloatArray,
                                                                             FloatArray, bool]:
    """``(t, torque, interpolated)`` on a uniform grid no coarser than ``max_step_s``: the record
    itself when already uniform and fine enough, else linear interpolation (first-order hold,
    as the quarter car's discretisation assumes) on ``record step / k``."""
    t, torque = trace.t_s, trace.torque_nm
    step = trace.step_s
    try:
        uniform_step(t)
        if step <= max_step_s * (1 + 1e-9):
            return t, torque, False
    except ValueError:
        pass
    fine = step / math.ceil(step / max_step_s - 1e-9)
    return (*resample_uniform(t, torque, fine), True)


def replay_trace(
    trace: TorqueTrace, params: QuarterCarParams, options: ReplayOptions
) -> tuple[Scenarios, dict[str, Any]]:
    """Both scenarios for a torque trace and their metrics (``sim.vibration.metrics``)."""
    t, torque, interpolated = replay_grid(trace, options.max_step_s)
    road = RoadSpec(road_class=road_class(options.road_class).name,
                    speed_m_s=options.speed_m_s, seed=options.seed)
    scenarios = run_scenarios(params, t, torque, road, options.ripple_only)
    summary = metrics(scenarios, options.centres_s, options.half_width_s)
    summary["replay_grid"] = {
        "torque_step_s": trace.step_s,
        "dt_s": summary["dt_s"],
        "interpolated": interpolated,
    }
    return scenarios, summary


def replay_recording(
    path: Path,
    options: ReplayOptions = ReplayOptions(),
    *,
    out_dir: Path | None = None,
    vehicle_file: Path | None = None,
    overrides: tuple[str, ...] = (),
    figures: bool = True,
) -> ReplayResult:
    """Replay a recording. With ``out_dir``, write ``replay.mcap``, ``replay.json`` and the
    Figs. 9-16 PNGs there. Errors a user can cause raise ``BenchError`` subclasses (exit 3)."""
    recording = read_recording(path, warn=False)
    trace = recorded_torque(recording, options.torque or default_torque_source(recording))
    params, vehicle_source = vehicle_for_replay(recording, vehicle_file, overrides)
    try:
        scenarios, vibration = replay_trace(trace, params, options)
    except ValueError as exc:
        raise InputFileError(path, f"{trace.topic}.{trace.field}: {exc}") from None
    summary: dict[str, Any] = {
        "replay": {
            "recording": str(path),
            "recording_status": recording.status,
            "start_time_ns": recording.run.start_time_ns if recording.run is not None else 0,
            "recording_warnings": list(recording.warnings),
            "torque_warnings": [w for w in (undersampling_warning(recording, trace),) if w],
            "torque_source": trace.source,
            "torque_note": _torque_note(options, trace),
            "torque_correction": trace.correction,
            "torque_gap_samples": trace.gap_samples,
            "torque_topic": trace.topic,
            "torque_field": trace.field,
            "torque_samples": int(trace.t_s.size),
            "dropped_samples": trace.dropped_samples,
            "vehicle_source": vehicle_source,
            "ripple_only": options.ripple_only,
        },
        **vibration,
    }
    result = ReplayResult(summary, scenarios, trace)
    if out_dir is not None:
        write_outputs(result, out_dir, recording.run, figures=figures)
    return result


def _torque_note(options: ReplayOptions, trace: TorqueTrace) -> str | None:
    """Which torque record the replay used, when that is not plain from the options."""
    if trace.topic == SENSOR_SAMPLES:
        gaps = f", {trace.gap_samples} missing samples interpolated" if trace.gap_samples else ""
        made = f"; {trace.correction}" if trace.correction else ""
        return f"the sensor's own samples{gaps}{made}"
    if options.torque or trace.source == MEASURED:
        return None
    return f"the recording has no {SENSOR_SCHEMA.topic}: replaying {trace.topic} {trace.field}"


def write_outputs(
    result: ReplayResult, out_dir: Path, source_run: RunInfo | None, *, figures: bool = True
) -> None:
    """``replay.mcap`` (on the source run's time axis), ``replay.json`` and the PNGs. A storage
    fault while writing them (a full disk, the directory removed) is ``RunAborted`` (exit 4,
    one line naming the directory and the fault)."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputFileError(out_dir, f"cannot create output directory: {exc.strerror}") from None
    try:
        _write_outputs(result, out_dir, source_run, figures)
    except OSError as exc:
        fault = storage_fault_text(exc, out_dir / MCAP_NAME)
        raise RunAborted(f"{out_dir}: replay not written: {fault}") from None


def _write_outputs(
    result: ReplayResult, out_dir: Path, source_run: RunInfo | None, figures: bool
) -> None:
    sc, summary = result.scenarios, result.summary
    files = {"mcap": out_dir / MCAP_NAME, "json": out_dir / JSON_NAME}
    write_replay_mcap(
        files["mcap"],
        run=_replay_run_info(result, source_run, out_dir),
        t_s=sc.t,
        torque_nm=sc.torque_nm,
        responses={"without": sc.without, "with": sc.with_ripple},
        params=sc.params,
    )
    if figures:
        half = summary["window"]["half_width_s"]
        windows = [(c - half, c + half) for c in summary["window"]["centres_s"]]
        suffix = f" (class {sc.road.road_class}, {sc.road.speed_m_s:g} m/s, " \
                 f"{result.trace.source} torque)"
        paths = plot_vibration_figures(sc.t, sc.without.signals(), sc.with_ripple.signals(),
                                       out_dir, windows=windows, title_suffix=suffix)
        files.update({p.stem: p for p in paths})
    summary["replay"]["outputs"] = {k: str(v) for k, v in files.items()}
    write_json(files["json"], stored_summary(summary, out_dir))
    result.out_dir, result.files = out_dir, files


def relative_path(path: str | Path, base: Path) -> str:
    """``path`` as seen from the directory ``base``: what a written file stores (a file moved
    with its directory still points right, and no machine path is written)."""
    return os.path.relpath(Path(path).resolve(), base.resolve())


def stored_summary(summary: dict[str, Any], base: Path) -> dict[str, Any]:
    """The replay summary with its file paths relative to ``base`` (the writing file's
    directory)."""
    info = dict(summary["replay"])
    info["recording"] = relative_path(info["recording"], base)
    if "outputs" in info:
        info["outputs"] = {k: relative_path(v, base) for k, v in info["outputs"].items()}
    return {**summary, "replay": info}


def vehicle_toml(params: QuarterCarParams) -> str:
    """The replayed quarter car as a ``[vehicle]`` table (the keys of ``configs/vehicle``)."""
    return tomli_w.dumps({"vehicle": {
        "unsprung_mass_kg": params.m1, "sprung_mass_kg": params.m2,
        "motor_mass_kg": params.m3, "tyre_stiffness_n_m": params.k1,
        "tyre_damping_n_s_m": params.c1, "suspension_stiffness_n_m": params.k2,
        "suspension_damping_n_s_m": params.c2, "wheel_radius_m": params.r,
    }})


def _replay_run_info(result: ReplayResult, source: RunInfo | None, out_dir: Path) -> RunInfo:
    road = result.scenarios.road
    extra = {
        "source_recording": relative_path(result.summary["replay"]["recording"], out_dir),
        "torque_source": result.trace.source,
        "road_class": road.road_class,
        "speed_m_s": repr(road.speed_m_s),
        "display_gain": repr(DISPLAY_GAIN),
    }
    if source is None:
        return RunInfo(protocol="replay", config_toml=vehicle_toml(result.scenarios.params),
                       seed=road.seed, start_time_ns=0, extra=extra)
    return RunInfo(protocol="replay", config_toml=vehicle_toml(result.scenarios.params),
                   seed=road.seed, clock=source.clock, start_time_ns=source.start_time_ns,
                   extra={"source_protocol": source.protocol, **extra})
