"""A protocol run on the bench, composed once: config and pre-flight, backend, clock, recorder,
host torque loop and runner, then ``summary.json``. ``bench run`` and ``bench paper`` call it."""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bench import traceability
from bench.backends import BenchPlan, open_backend
from bench.clocks import ClockKind, current_nice, make_clock, raise_priority, restore_priority
from bench.config import DEFAULT_BENCH_CONFIG, LoadedConfig, load_config, protocol_config_path
from bench.config.document import display_path
from bench.errors import ConfigError
from bench.extra_instruments import ExtraInstruments
from bench.protocols import BenchProtocol, build_protocol
from bench.recording.durable_file import storage_fault_text
from bench.recording.recorder import Recorder
from bench.recording.run_info import RunInfo
from bench.run import Progress, Runner, RunPlan, RunResult, StopFlag, preflight
from bench.session.files import RUNS_DIR, new_run_directory, refuse_existing_run, write_summary
from bench.session.indexing import catalogue_run
from bench.session.signals import EStop
from bench.session.storage import check_free_space, estimate_recording_bytes

if TYPE_CHECKING:
    from bench.recording.rerun_sink import RerunSink
    from bench.viewer.live import LiveView

# A progress display for a run: called with the protocol's name and its tick count, it gives a
# context manager yielding the runner's per-tick callback.
ProgressFactory = Callable[[str, int], contextlib.AbstractContextManager[Progress]]


@dataclass(frozen=True)
class PreparedRun:
    """A run ready to start: its config, its protocol and the bench plan (pre-flight done)."""

    loaded: LoadedConfig
    protocol: BenchProtocol
    plan: BenchPlan


def prepare(name: str, config_path: Path, overrides: tuple[str, ...]) -> tuple[LoadedConfig,
                                                                               BenchProtocol]:
    """Load the bench and protocol config, build the protocol, run every pre-flight check."""
    prepared = prepare_run(name, config_path, overrides)
    return prepared.loaded, prepared.protocol


def prepare_run(name: str, config_path: Path, overrides: tuple[str, ...], *,
                realtime: bool = False) -> PreparedRun:
    """Load the bench and protocol config, build the protocol, resolve the bench plan (once:
    profiles, units, sample plan, poll plan, line budgets, PI gains) and run every pre-flight
    check against it. ``realtime``: the real-time clock (always on hardware)."""
    protocol_file = protocol_config_path(name)
    loaded = load_config([config_path, protocol_file], overrides, ("bench", "protocol"))
    config = loaded.config
    bench_source, protocol_source = display_path(config_path), display_path(protocol_file)
    assert config.bench is not None and config.protocol is not None
    if config.protocol.name != name:
        raise ConfigError(protocol_source, "protocol.name",
                          f"is {config.protocol.name!r}, but the command runs {name!r}")
    if config.motor is None and config.bench.backend == "sim":
        raise ConfigError(bench_source, "[motor]", "the sim backend needs a motor table "
                          "(include one of configs/motor/*.toml)")
    try:
        protocol = build_protocol(name, config.protocol, config.bench.tick_hz, protocol_source,
                                  bench=config)
        preflight(protocol.schedule, config.limits, protocol_source)
        clock: ClockKind = (
            "realtime" if realtime or config.bench.backend == "hardware" else "virtual"
        )
        plan = BenchPlan.resolve(config, bench_source, clock)  # checks every line's budget
    except ConfigError as exc:
        raise _named_by_override(exc, overrides) from None
    return PreparedRun(loaded, protocol, plan)


def _named_by_override(exc: ConfigError, overrides: tuple[str, ...]) -> ConfigError:
    """The error again, naming the ``--set`` that gave its key when one did."""
    for override in reversed(overrides):
        if override.partition("=")[0].strip() == exc.key:
            return ConfigError(f"--set {override}", exc.key, exc.message)
    return exc


def _view_sink(view: LiveView | None, info: RunInfo) -> RerunSink | None:
    """The live view's sink: an efficiency map's also sends its points as they finish."""
    if view is None:
        return None
    if info.protocol == "efficiency-map":
        from bench.analysis.efficiency_live import SweepSink

        return SweepSink(view.stream, info, info.start_time_ns)
    return view.sink(info.start_time_ns)


def execute(
    name: str,
    *,
    config_path: Path = DEFAULT_BENCH_CONFIG,
    overrides: tuple[str, ...] = (),
    out: Path | None = None,
    realtime: bool = False,
    view: LiveView | None = None,
    progress: ProgressFactory | None = None,
    dut: str | None = None,
    operator: str | None = None,
    announce: Callable[[str], None] | None = None,
    signals: bool = True,
    stop: StopFlag | None = None,
) -> tuple[RunResult, Path]:
    """Run protocol ``name``; returns the result and the run directory (summary.json written,
    atomically; when it cannot be, ``result.summary_error`` says why and ``result.summary_data``
    holds it; the run added to its catalogue). ``view``: an open live view
    (``bench.viewer.live_view``) the recording also feeds; ``progress``: a display of the ticks
    done (none by default); ``dut``, ``operator``: the traceability of the run
    (``bench.traceability``); ``announce``: where the pre-flight's lines of the plan go (they
    are events of the recording too); ``signals``: SIGINT and SIGTERM stop the run (its safe
    sequence, then the recording's end: only on the main thread; a run on another thread, a
    study's point, goes without); ``stop``: a stop request another thread may make
    (``StopFlag.request``: the run stops as on a signal, safe sequence first), instead of the
    signals."""
    refuse_existing_run(out)  # before the configs are read and the backend starts (~1.6 s)
    prepared = prepare_run(name, config_path, overrides, realtime=realtime)
    loaded, protocol, bench_plan = prepared.loaded, prepared.protocol, prepared.plan
    plan_lines = protocol.preflight_lines()
    if announce is not None:
        for line in plan_lines:
            announce(line)
    config = loaded.config
    assert config.bench is not None
    trace = traceability.resolve(loaded, config_path, dut=dut, operator=operator,
                                 source=display_path(config_path))
    needed = estimate_recording_bytes(config, protocol.schedule, display_path(config_path),
                                      samples=bench_plan.samples)
    check_free_space(out or RUNS_DIR, needed, f"--out {out}" if out else str(RUNS_DIR))
    clock_kind = bench_plan.clock
    # before the backend starts its threads and the served bench: they inherit it; the
    # caller's own back after the run
    nice_before = current_nice()
    priority = raise_priority() if clock_kind == "realtime" else None
    try:
        backend = open_backend(bench_plan, loaded)
    except BaseException:
        restore_priority(nice_before)
        raise
    try:
        # [[instruments]]: profiles and limits checked before the run directory exists
        extras = ExtraInstruments(config.instruments, backend.sensor.client,
                                  display_path(config_path), own=backend.extra_clients,
                                  threaded=clock_kind == "realtime")
        run_dir = new_run_directory(out, name)
        clock = make_clock(clock_kind, config.bench.tick_hz)
        info = RunInfo(protocol=name, config_toml=loaded.toml_text, seed=config.bench.seed,
                       clock=clock_kind, extra={"backend": backend.name, **backend.describe(),
                                                **trace.metadata()})
        sink = _view_sink(view, info)
        recorder = Recorder(run_dir / "run.mcap", run=info, rerun=sink)
        if bench_plan.samples_off is not None:
            recorder.event(0.0, "warning", bench_plan.samples_off)
        for warning in trace.warnings:
            recorder.event(0.0, "warning", warning)
        if priority is not None:
            recorder.event(0.0, "info", f"real time {priority}")
        for line in plan_lines:
            recorder.event(0.0, "info", f"pre-flight: {line.strip()}")
        plan = RunPlan.of(bench_plan, extras=extras or None)
        estop = EStop() if signals and stop is None else None
        runner = Runner(protocol, backend, clock, recorder, plan, stop=stop or estop)
        shown = (progress(name, protocol.schedule.duration_ticks) if progress is not None
                 else contextlib.nullcontext(None))
        with estop if estop is not None else contextlib.nullcontext(), shown as tick_progress:
            runner.progress = tick_progress
            result = runner.run()
    finally:
        backend.close()
        restore_priority(nice_before)
    world = backend.realtime_stats()  # the simulated world's overruns in real time, else None
    summary = _summary(result, run_dir, clock_kind, protocol, config.bench.seed, backend.name,
                       world)
    summary["traceability"] = trace.as_dict()
    try:
        outputs = protocol.write_outputs(run_dir)  # from the finished recording (aborted too)
    except OSError as exc:  # a full disk: the run's result stands, the outputs are missing
        outputs, summary["outputs_error"] = {}, storage_fault_text(exc, run_dir / "outputs")
    if outputs:
        summary["outputs"] = outputs
    if extras:
        summary["instruments"] = extras.summary()  # [[instruments]]: reads, failures, sentinels
    result.summary_data = summary
    # the result on disk first, whatever the catalogue: this write says whether it is on disk
    result.summary_error = write_summary(run_dir / "summary.json", summary)
    # then the catalogue (which may take the last room of a full disk), and the summary again
    # with its keys: a failed second write leaves the first summary whole (an atomic rename)
    # and the run in the catalogue, so nothing is lost and nothing more is said
    if catalogue_run(run_dir, summary, info.to_metadata(), config.catalogue.url,
                     write=write_summary) is None:
        result.summary_error = None  # on disk after all, with the catalogue's keys
    return result, run_dir


def _summary(result: RunResult, run_dir: Path, clock: str, protocol: BenchProtocol, seed: int,
             backend: str, realtime_world: dict[str, float] | None) -> dict[str, Any]:
    return {
        **result.summary(),
        "backend": backend,
        "realtime_world": realtime_world,
        "clock": clock,
        "seed": seed,
        "tick_hz": protocol.schedule.tick_hz,
        "duration_s": protocol.schedule.duration_s,
        "step_time_s": protocol.step_time_s,
        "step_tick": protocol.step_tick,
        "run_dir": str(run_dir),
        "recording": str(run_dir / "run.mcap"),
    }
