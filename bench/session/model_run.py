"""The pure motor model on the step-load protocol, no drivers, recorded once: the ground truth
to ``run.mcap`` (``/sim/motor``, control rate). ``bench sim step-load`` and ``bench paper``
(its simulation curves) both run it through :func:`run_model` and :func:`record_model_run`."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bench.analysis.step_load import step_load_metrics
from bench.config import LoadedConfig, load_config, protocol_config_path
from bench.config.document import display_path
from bench.errors import ConfigError, RunAborted
from bench.recording import Recorder, RunInfo
from bench.recording.topics import SIM_MOTOR
from bench.session.files import new_run_directory, write_summary
from sim.step_load import simulate_step_load
from sim.world import LoadMode, World, WorldParameters

if TYPE_CHECKING:
    from bench.viewer.live import LiveView

MODEL_PROTOCOL = "sim-step-load"  # the recording's protocol name
LOAD_MODES = {"ideal": LoadMode.IDEAL_TORQUE, "torque": LoadMode.TORQUE,
              "current": LoadMode.CURRENT}

ViewOpener = Callable[[], contextlib.AbstractContextManager["LiveView | None"]]


@dataclass(frozen=True)
class ModelRun:
    """A pure-model run: its parameters, its columns (``/sim/motor``) and how long it took."""

    loaded: LoadedConfig
    load_mode: str
    seed: int
    params: WorldParameters
    columns: dict[str, np.ndarray]
    wall_s: float  # the simulation alone
    jit_load_s: float  # loading (or compiling) the kernel before it


def load_model_config(motor_path: Path, overrides: tuple[str, ...]) -> LoadedConfig:
    """A motor config with the step-load protocol; refused (exit 3) when the step is after the
    end of the run."""
    loaded = load_config([motor_path, protocol_config_path("step-load")], overrides, ("motor",))
    protocol = loaded.config.protocol
    assert protocol is not None
    if protocol.step_time_s > protocol.duration_s:
        raise ConfigError(loaded.source, "protocol.step_time_s", f"{protocol.step_time_s:g} s "
                          f"is after the end of the run (duration_s = {protocol.duration_s:g} s)")
    return loaded


def run_model(loaded: LoadedConfig, *, load_mode: str = "ideal", seed: int = 0) -> ModelRun:
    """Simulate ``loaded``'s ``[protocol]`` on its motor (``load_mode``: a :data:`LOAD_MODES`
    name; ``seed``: the sensor noise's)."""
    protocol = loaded.config.protocol
    assert protocol is not None
    params = WorldParameters.from_config(loaded.config)
    started = time.perf_counter()
    World(params).advance(1)  # load (or compile) the kernel before the clock starts
    jit_s = time.perf_counter() - started
    started = time.perf_counter()
    columns = simulate_step_load(
        params, speed_reference_rad_s=protocol.speed_reference_rad_s,
        load_torque_nm=protocol.load_torque_nm, step_time_s=protocol.step_time_s,
        duration_s=protocol.duration_s, seed=seed, load_mode=LOAD_MODES[load_mode],
    )
    wall_s = time.perf_counter() - started
    return ModelRun(loaded, load_mode, seed, params, columns, wall_s, jit_s)


def record_model_run(run: ModelRun, path: Path, *, view: LiveView | None = None,
                     start_time_ns: int | None = None) -> Path:
    """Write ``run``'s ground truth to ``path`` (``/sim/motor`` and the protocol's events);
    ``start_time_ns``: bench time zero of the recording (default: now). Returns ``path``."""
    protocol = run.loaded.config.protocol
    assert protocol is not None
    info = RunInfo(protocol=MODEL_PROTOCOL, config_toml=run.loaded.toml_text, seed=run.seed,
                   clock="virtual", extra={"backend": "pure-model", "load_mode": run.load_mode})
    if start_time_ns is not None:
        info = replace(info, start_time_ns=start_time_ns)
    sink = view.sink(info.start_time_ns) if view is not None else None
    with Recorder(path, run=info, rerun=sink) as recorder:
        columns = run.columns
        fields = {name: values for name, values in columns.items() if name != "t_s"}
        recorder.event(0.0, "info", "pure model: speed reference on, no drivers")
        recorder.write(SIM_MOTOR, columns["t_s"], **fields)
        recorder.event(protocol.step_time_s, "info",
                       f"load step to {protocol.load_torque_nm:g} Nm")
        recorder.finish("success")
    return path


def sim_step_load(
    motor_path: Path,
    overrides: tuple[str, ...] = (),
    *,
    load_mode: str = "ideal",
    out: Path | None = None,
    open_view: ViewOpener | None = None,
) -> dict[str, Any]:
    """``bench sim step-load``: the recorded model run and its step-load metrics in ``out`` (or
    ``runs/<time>-sim-step-load``); returns the ``summary.json`` it writes there.
    ``open_view``: opens the live view the recording feeds."""
    loaded = load_model_config(motor_path, overrides)
    protocol = loaded.config.protocol
    assert protocol is not None
    run = run_model(loaded, load_mode=load_mode)
    run_dir = new_run_directory(out, MODEL_PROTOCOL)
    with (open_view or contextlib.nullcontext)() as live:
        recording = record_model_run(run, run_dir / "run.mcap", view=live)
    columns = run.columns
    metrics = step_load_metrics(
        columns["t_s"], columns["omega_rad_s"], columns["te_nm"],
        step_time_s=protocol.step_time_s, speed_reference_rad_s=protocol.speed_reference_rad_s,
        load_torque_nm=protocol.load_torque_nm,
    )
    summary = {
        "motor": display_path(motor_path),
        "load_mode": load_mode,
        "control_hz": run.params.control.control_hz,
        "steps": int(columns["t_s"].size),
        "metrics": metrics,
        "sim_wall_s": run.wall_s,
        "realtime_factor": protocol.duration_s / run.wall_s,
        "jit_load_s": run.jit_load_s,
        "recording": str(recording),
    }
    error = write_summary(run_dir / "summary.json", summary)
    if error is not None:
        raise RunAborted(f"{run_dir / 'summary.json'}: not written: {error}")
    return summary
