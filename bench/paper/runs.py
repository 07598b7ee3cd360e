"""The three runs of the reproduction, each through the project's public entry points.

1. The pure motor model (``bench.session.model_run``, as ``bench sim step-load``; the ``paper``
   preset as published): the paper's simulation curves of Figs. 4-6.
2. The simulated bench (``bench run step-load``: drivers over a pty and a CAN bus, the powder
   brake, the sensor, the host torque loop): the paper's experimental curves of Figs. 4-6.
3. The bench run's recorded ground-truth torque replayed into the quarter car with and without
   ripple (``bench replay``): Figs. 9-16, with ``Fe = Te / r`` from the full torque (eq. 5) and,
   for comparison, from the ripple alone (``sim.vibration.torque_ripple``: the torque minus its
   50 ms moving mean, as ``bench replay --ripple-only``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from bench.analysis.step_load import step_load_metrics
from bench.analysis.step_load_run import analyze_step_load, resolve_parameters
from bench.config import (
    DEFAULT_BENCH_CONFIG,
    DEFAULT_MOTOR_CONFIG,
    LoadedConfig,
    load_config,
    protocol_config_path,
)
from bench.errors import ConfigError, RunAborted
from bench.instruments import SENSOR_SCHEMA
from bench.paper.timing import (
    TARGET_FRACTION,
    smoothed_settling_time,
    time_to_reach,
)
from bench.recording import Recording, read_recording
from bench.recording.topics import SIM_MOTOR
from bench.replay import (
    ReplayOptions,
    ReplayResult,
    TorqueSource,
    replay_recording,
)
from bench.replay.replay import replay_trace
from bench.session.bench_run import execute
from bench.session.model_run import record_model_run, run_model

QUICK_DURATION_S = 3.0  # --quick: long enough for the loaded window [step + 1 s, end]
SPEED_BAND = 0.01  # recovery: within 1 % of the reference
TORQUE_BAND = 0.05  # settling: within 5 % of the load
LATE_WINDOW_AFTER_STEP_S = 0.2  # the paper's 1.7 s window is 0.2 s after its 1.5 s step
EARLY_WINDOW_S = 0.1  # and its first window is at 0.1 s


@dataclass(frozen=True)
class PaperOptions:
    """Which configurations to run and how long; the road of the vibration replay."""

    bench_config: Path = DEFAULT_BENCH_CONFIG
    model_config: Path = DEFAULT_MOTOR_CONFIG
    bench_overrides: tuple[str, ...] = ()
    model_overrides: tuple[str, ...] = ()
    duration_s: float | None = None  # None: the protocol's own (5 s)
    road_class: str = "B"
    speed_m_s: float = 30.0
    seed: int = 0
    torque: TorqueSource = "truth"

    def check(self) -> None:
        """Validate both configurations (ConfigError, exit 3) before anything is written."""
        load_config([self.model_config, protocol_config_path("step-load")],
                    self.overrides(self.model_overrides), require=("motor",))
        load_config([self.bench_config, protocol_config_path("step-load")],
                    self.overrides(self.bench_overrides), require=("bench", "motor"))

    def overrides(self, own: tuple[str, ...]) -> tuple[str, ...]:
        if self.duration_s is None:
            return own
        return (*own, f"protocol.duration_s={self.duration_s!r}")


@dataclass
class StepRun:
    """One step-load run: its metrics, the time measures and the curves of Figs. 4-6."""

    label: str
    config: LoadedConfig
    recording_path: Path
    metrics: dict[str, Any]
    timing: dict[str, float]
    curves: dict[str, np.ndarray]  # t_s, speed_rad_s, torque_nm
    truth_curves: dict[str, np.ndarray] | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def _timing(t: np.ndarray, speed: np.ndarray, torque: np.ndarray, *, step_s: float,
            speed_ref: float, load: float) -> dict[str, float]:
    return {
        "time_to_target_s": time_to_reach(t, speed, TARGET_FRACTION * speed_ref),
        "speed_recovery_smoothed_s": smoothed_settling_time(
            t, speed, speed_ref, SPEED_BAND * abs(speed_ref), step_s),
        "torque_settling_smoothed_s": smoothed_settling_time(
            t, torque, load, TORQUE_BAND * abs(load), step_s),
    }


def model_run(options: PaperOptions, out_dir: Path) -> StepRun:
    """The pure model (no drivers, the step applied at the shaft) recorded to
    ``out_dir/run.mcap`` (``/sim/motor``)."""
    loaded = load_config([options.model_config, protocol_config_path("step-load")],
                         options.overrides(options.model_overrides), require=("motor",))
    protocol = loaded.config.protocol
    assert protocol is not None
    if protocol.step_time_s + 1.0 >= protocol.duration_s:
        raise ConfigError(loaded.source, "protocol.duration_s",
                          f"{protocol.duration_s:g} s leaves no loaded window after the step at "
                          f"{protocol.step_time_s:g} s (need more than step + 1 s)")
    out_dir.mkdir(parents=True, exist_ok=True)
    path = record_model_run(run_model(loaded, seed=options.seed), out_dir / "run.mcap",
                            start_time_ns=0)
    recording = read_recording(path, warn=False)  # the figures and metrics use the file
    truth = recording[SIM_MOTOR]
    t, speed, torque = truth["t_s"], truth["omega_rad_s"], truth["te_nm"]
    kwargs = {"step_time_s": protocol.step_time_s,
              "speed_reference_rad_s": protocol.speed_reference_rad_s,
              "load_torque_nm": protocol.load_torque_nm}
    return StepRun(
        label="simulation (pure model)", config=loaded, recording_path=path,
        metrics=step_load_metrics(t, speed, torque, **kwargs),
        timing=_timing(t, speed, torque, step_s=protocol.step_time_s,
                       speed_ref=protocol.speed_reference_rad_s, load=protocol.load_torque_nm),
        curves={"t_s": t, "speed_rad_s": speed, "torque_nm": torque},
        extra={"protocol": protocol.model_dump()},
    )


def bench_run(options: PaperOptions, out_dir: Path) -> StepRun:
    """``bench run step-load`` on the simulated bench into ``out_dir`` (virtual clock), then the
    ``bench analyze`` metrics of its recording (sensor data; ground truth beside)."""
    result, run_dir = execute("step-load", config_path=options.bench_config,
                              overrides=options.overrides(options.bench_overrides),
                              out=out_dir)
    if result.status == "abort":
        raise RunAborted(f"bench run aborted: {result.reason} (recording {run_dir / 'run.mcap'})")
    loaded = load_config([options.bench_config, protocol_config_path("step-load")],
                         options.overrides(options.bench_overrides))
    assert loaded.config.protocol is not None and loaded.config.bench is not None
    last_tick_s = loaded.config.protocol.duration_s - 1.0 / loaded.config.bench.tick_hz
    recording = protocol_part(read_recording(run_dir / "run.mcap", warn=False), last_tick_s)
    parameters = resolve_parameters(recording)
    analysis = analyze_step_load(recording, parameters)
    sensor = recording[SENSOR_SCHEMA.topic]
    t, speed, torque = sensor["t_s"], sensor["speed_rad_s"], sensor["torque_nm"]
    truth = _truth_curves(recording)
    return StepRun(
        label="bench (simulated, sensor)", config=loaded, recording_path=run_dir / "run.mcap",
        metrics=analysis,
        timing=_timing(t, speed, torque, step_s=parameters.step_time_s,
                       speed_ref=parameters.speed_reference_rad_s,
                       load=parameters.load_torque_nm),
        curves={"t_s": t, "speed_rad_s": speed, "torque_nm": torque},
        truth_curves=truth,
        extra={"status": result.status, "reason": result.reason,
               "acceptance": [c.as_dict() for c in result.checks],
               "step_time_s": parameters.step_time_s, "wall_s": result.wall_s},
    )


def protocol_part(recording: Recording, last_tick_s: float) -> Recording:
    """The recording up to the protocol's last tick, ``t <= last_tick_s``: the safe sequence
    that follows (load released, drive disabled) is not part of the step-load test."""
    end = last_tick_s + 1e-9
    topics = {
        topic: {name: values[columns["t_s"] <= end] for name, values in columns.items()}
        for topic, columns in recording.topics.items()
    }
    events = [e for e in recording.events if e.t_s <= end]
    return replace(recording, topics=topics, events=events)


def _truth_curves(recording: Recording) -> dict[str, np.ndarray] | None:
    truth = recording.topics.get(SIM_MOTOR)
    if truth is None:
        return None
    return {"t_s": truth["t_s"], "speed_rad_s": truth["omega_rad_s"],
            "torque_nm": truth["te_nm"]}


@dataclass
class Vibration:
    """The replay with the full torque (files written) and with the ripple alone."""

    full: ReplayResult
    ripple_only: dict[str, Any]
    context: dict[str, float]


def vibration(recording_path: Path, step_time_s: float, options: PaperOptions,
              out_dir: Path) -> Vibration:
    """Replay the bench run: windows at 0.1 s and 0.2 s after the step (1.7 s in the paper)."""
    centres = (EARLY_WINDOW_S, round(step_time_s + LATE_WINDOW_AFTER_STEP_S, 6))
    replay_options = ReplayOptions(road_class=options.road_class, speed_m_s=options.speed_m_s,
                                   seed=options.seed, torque=options.torque, centres_s=centres)
    full = replay_recording(recording_path, replay_options, out_dir=out_dir)
    # the ripple alone: the same replay as `bench replay --ripple-only` (sim.vibration's
    # torque_ripple, the one definition the study's torque.ripple_only uses too)
    _, ripple_only = replay_trace(full.trace, full.scenarios.params,
                                  replace(replay_options, ripple_only=True))
    return Vibration(full, ripple_only, _window_context(full, centres))


def _window_context(full: ReplayResult, centres: tuple[float, ...]) -> dict[str, float]:
    """Numbers the report quotes when explaining a difference: torque, Fe and road-only peaks
    in each window."""
    sc = full.scenarios
    half = full.summary["window"]["half_width_s"]
    context: dict[str, float] = {"fe_static_n": float(np.mean(sc.fe[sc.t >= centres[-1]]))}
    for name, c in zip(("early", "late"), centres, strict=True):
        inside = np.abs(sc.t - c) <= half + 1e-12
        context[f"{name}_centre_s"] = c
        context[f"{name}_torque_mean_nm"] = float(np.mean(sc.torque_nm[inside]))
        context[f"{name}_fe_mean_n"] = float(np.mean(sc.fe[inside]))
        context[f"{name}_fe_ripple_pp_n"] = float(np.ptp(sc.fe[inside]))
        context[f"{name}_ft_peak_without_n"] = float(np.max(np.abs(sc.without.ft[inside])))
        context[f"{name}_z1dd_peak_without"] = float(np.max(np.abs(sc.without.z1dd[inside])))
    context["tyre_offset_mm"] = context["fe_static_n"] / sc.params.k1 * 1e3
    context["ripple_rms_n"] = float(np.std(sc.fe[sc.t >= centres[-1]]))
    return {k: (v if math.isfinite(v) else math.nan) for k, v in context.items()}
