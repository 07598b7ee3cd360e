"""``bench paper``: the paper end to end, seeded and deterministic, and its report.

Runs (see :mod:`bench.paper.runs`), then measures every quantity the paper states
(:data:`bench.paper.claims.CLAIMS`) from what the runs wrote, and writes ``report.md``,
``paper.json`` and the figures into one directory::

    OUT/report.md  paper.json  figures/fig04_torque.png fig05_speed.png fig06_torque_speed.png
    OUT/model/run.mcap               the pure model (/sim/motor)
    OUT/bench/run.mcap summary.json  the simulated bench run
    OUT/replay/replay.mcap replay.json fig09_fn.png ... fig16_z2.png
"""

from __future__ import annotations

import math
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

from bench.config import load_config, protocol_config_path
from bench.errors import ConfigError, InputFileError, RunAborted
from bench.jsonable import write_json
from bench.paper.claims import CLAIMS, Claim, fill
from bench.paper.figures import write_step_load_figures
from bench.paper.report import PaperResult, render_report
from bench.paper.runs import (
    PaperOptions,
    StepRun,
    Vibration,
    bench_run,
    model_run,
    vibration,
)
from bench.recording.durable_file import storage_fault_text
from bench.replay import ReplayOptions
from bench.replay.replay import replay_trace, stored_summary

SEEDS = 8  # road seeds for the spread of the window-peak growth rates
QUICK_SEEDS = 3
SPREAD_SIGNALS = ("ft", "fn", "z1dd", "z2dd")
EXPORTED_FIGURES = ("figures/fig04_torque.png", "figures/fig05_speed.png",
                    "replay/fig10_ft.png", "replay/fig11_z1dd.png")


# The steps and their usual share of the wall time (the progress bar's ETA).
STEPS = {"model": 0.1, "bench": 0.3, "vibration": 0.4, "seed_spread": 0.05, "figures": 0.15}
StepProgress = Callable[[str, float], None]  # (step starting, share of the work done before it)


def reproduce_paper(
    out_dir: Path, options: PaperOptions | None = None, *, seeds: int = SEEDS,
    export_figures: Path | None = None, progress: StepProgress | None = None,
) -> PaperResult:
    """Run everything into ``out_dir`` (which must not hold a previous reproduction); with
    ``export_figures``, also copy a few figures there (the README's ``docs/figures``);
    ``progress`` is told each step as it starts. A storage fault on the way (a full disk, the
    directory removed) is ``RunAborted`` (exit 4, one line); what was written stays."""
    options = options or PaperOptions()
    check_configs(options)
    try:
        return _reproduce(out_dir, options, seeds, export_figures, progress)
    except OSError as exc:
        fault = storage_fault_text(exc, out_dir / "paper.json")
        raise RunAborted(f"{out_dir}: paper not written: {fault}") from None


def _reproduce(out_dir: Path, options: PaperOptions, seeds: int, export_figures: Path | None,
               progress: StepProgress | None) -> PaperResult:
    if (out_dir / "report.md").exists() or (out_dir / "bench" / "run.mcap").exists():
        raise ConfigError(f"--out {out_dir}", None,
                          "already holds a reproduction; choose another directory")
    wall: dict[str, float] = {}
    started = time.perf_counter()
    model = _timed(wall, "model", lambda: model_run(options, out_dir / "model"), progress)
    bench = _timed(wall, "bench", lambda: bench_run(options, out_dir / "bench"), progress)
    vib = _timed(wall, "vibration", lambda: vibration(
        bench.recording_path, float(bench.extra["step_time_s"]), options, out_dir / "replay"),
        progress)
    spread = _timed(wall, "seed_spread", lambda: seed_spread(vib, seeds), progress)
    figures = _timed(wall, "figures",
                     lambda: write_step_load_figures(model, bench, out_dir / "figures"), progress)
    if progress is not None:
        progress("report", 1.0)
    measured = measurements(model, bench, vib, spread, options)
    claims = [claim_row(c, measured) for c in CLAIMS]
    runs = _runs_summary(model, bench, vib, figures, out_dir)
    wall["total"] = time.perf_counter() - started
    result = PaperResult(out_dir, measured, claims, runs, wall)
    (out_dir / "report.md").write_text(render_report(result, options, seeds))
    write_json(out_dir / "paper.json", {
        "options": {**asdict(options), "seeds": seeds},
        "wall_s": wall, "claims": claims, "measured": measured, "runs": runs,
    })
    if export_figures is not None:
        _export(out_dir, export_figures)
    return result


def check_configs(options: PaperOptions) -> None:
    """Load both configurations first, so that a bad file or ``--set`` fails before any run."""
    load_config([options.model_config, protocol_config_path("step-load")],
                options.overrides(options.model_overrides), require=("motor",))
    load_config([options.bench_config, protocol_config_path("step-load")],
                options.overrides(options.bench_overrides),
                require=("bench", "protocol", "vehicle"))


def _timed(wall: dict[str, float], name: str, step: Any,
           progress: StepProgress | None = None) -> Any:
    if progress is not None:
        progress(name, sum(share for key, share in STEPS.items() if key in wall))
    started = time.perf_counter()
    value = step()
    wall[name] = time.perf_counter() - started
    return value


def seed_spread(vib: Vibration, seeds: int) -> dict[str, list[float]]:
    """Window-peak growth rates (full torque) for road seeds ``0 .. seeds - 1``: how much of a
    growth rate is the road sample rather than the motor."""
    full = vib.full
    centres = tuple(full.summary["window"]["centres_s"])
    road = full.summary["road"]
    spread: dict[str, list[float]] = {}
    for seed in range(seeds):
        options = ReplayOptions(road_class=road["class"], speed_m_s=road["speed_m_s"], seed=seed,
                                torque=full.trace.source, centres_s=centres)
        _, summary = replay_trace(full.trace, full.scenarios.params, options)
        for name in SPREAD_SIGNALS:
            peaks = summary["signals"][name]["peak_growth_pct"]
            for label, centre in zip(("early", "late"), centres, strict=True):
                value = peaks.get(f"{centre:g}")
                spread.setdefault(f"{name}_peak_{label}", []).append(
                    math.nan if value is None else float(value))
    return spread


def measurements(model: StepRun, bench: StepRun, vib: Vibration,
                 spread: dict[str, list[float]], options: PaperOptions) -> dict[str, Any]:
    """Every number the claims and their notes use, computed from the runs."""
    m: dict[str, Any] = {}
    mm, bm = model.metrics, bench.metrics
    truth = bm.get("ground_truth", {})
    ripple = bm.get("sensor_samples", bm)  # the sensor's own samples when the run read them
    m.update({
        "model_no_load_torque_nm": mm["no_load"]["torque_mean_nm"],
        "model_loaded_torque_nm": mm["loaded"]["torque_mean_nm"],
        "model_torque_ripple_pct": mm["loaded"]["torque_ripple_pct"],
        "model_speed_ripple_pct": mm["loaded"]["speed_ripple_pct"],
        "model_rise_90_s": mm["speed_rise_time_s"],
        "model_time_to_target_s": model.timing["time_to_target_s"],
        "bench_no_load_torque_nm": bm["no_load"]["torque_mean_nm"],
        "bench_loaded_torque_nm": bm["loaded"]["torque_mean_nm"],
        "bench_torque_ripple_pct": ripple["loaded"]["torque_ripple_pct"],
        "bench_speed_ripple_pct": ripple["loaded"]["speed_ripple_pct"],
        "bench_ripple_source": ripple.get("source", "/bench/sensor"),
        "bench_rise_90_s": bm["speed_rise_time_s"],
        "bench_speed_dip_rad_s": bm["speed_dip_rad_s"],
        "bench_recovery_strict_s": bm["speed_recovery_time_s"],
        "bench_settling_strict_s": bm["torque_settling_time_s"],
        "bench_time_to_target_s": bench.timing["time_to_target_s"],
        "bench_recovery_smoothed_s": bench.timing["speed_recovery_smoothed_s"],
        "bench_settling_smoothed_s": bench.timing["torque_settling_smoothed_s"],
        "truth_torque_ripple_pct": truth.get("loaded", {}).get("torque_ripple_pct", math.nan),
        "truth_speed_ripple_pct": truth.get("loaded", {}).get("speed_ripple_pct", math.nan),
    })
    mc, bc = model.config.config, bench.config.config
    assert mc.motor is not None and bc.motor is not None
    m["model_speed_ramp_rad_s2"] = mc.control.speed_ramp_rad_s2
    m["motor_rated_power_w"] = mc.motor.rated_power_w
    m["bench_load_inertia_kg_m2"] = bc.mechanics.load_inertia_kg_m2
    ramp = bc.control.speed_ramp_rad_s2  # None: a step reference, no ramp torque to state
    m["bench_ramp_torque_nm"] = math.nan if ramp is None else bc.mechanics.load_inertia_kg_m2 * ramp
    m["bench_speed_bandwidth_hz"] = bc.control.speed_bandwidth_hz
    m["bench_drag_torque_nm"] = bc.mechanics.drag_torque_nm
    m["model_drag_torque_nm"] = mc.mechanics.drag_torque_nm
    m["model_load_torque_nm"] = mc.protocol.load_torque_nm if mc.protocol else math.nan
    full, params = vib.full.summary, vib.full.scenarios.params
    m["vehicle_r_m"] = params.r
    m["eq7_speed_rpm"] = full["road"]["speed_m_s"] / (2 * math.pi * params.r) * 60.0
    m["eq8_torque_nm"] = 9550.0 * mc.motor.rated_power_w / 1000.0 / m["eq7_speed_rpm"]
    centres = [f"{c:g}" for c in full["window"]["centres_s"]]
    for prefix, summary in (("vib", full), ("rip", vib.ripple_only)):
        for name, signal in summary["signals"].items():
            m[f"{prefix}_{name}_rms"] = signal["rms_growth_pct"]
            for label, centre in zip(("early", "late"), centres, strict=True):
                value = signal["peak_growth_pct"].get(centre)
                m[f"{prefix}_{name}_peak_{label}"] = math.nan if value is None else value
    m["vib_ft_minus_fn_rms_growth"] = m["vib_ft_rms"] - m["vib_fn_rms"]
    m["rip_ft_minus_fn_rms_growth"] = m["rip_ft_rms"] - m["rip_fn_rms"]
    m.update({f"ctx_{k}": v for k, v in vib.context.items()})
    unsprung = params.m1 + params.m3
    m["ctx_early_z1dd_from_ripple"] = vib.context["early_fe_ripple_pp_n"] / unsprung
    m["ctx_late_z1dd_from_ripple"] = vib.context["late_fe_ripple_pp_n"] / unsprung
    m["window_half_s"] = full["window"]["half_width_s"]
    m["road_class"] = full["road"]["class"]
    m["road_speed_m_s"] = full["road"]["speed_m_s"]
    m["road_seed"] = full["road"]["seed"]
    seeds = len(next(iter(spread.values()), []))
    m["seeds_last"] = seeds - 1
    for key, values in spread.items():
        finite = [v for v in values if math.isfinite(v)]
        m[f"seedmin_{key}"] = min(finite) if finite else math.nan
        m[f"seedmax_{key}"] = max(finite) if finite else math.nan
    return m


def _pct(value: float) -> str:
    return "n/a" if not math.isfinite(value) else f"{value:+.2f} %"


def claim_row(claim: Claim, measured: dict[str, Any]) -> dict[str, Any]:
    """One row of the table: the paper's value beside ours, the agreement and the note."""
    value = claim.value(measured)
    status, reason = claim.verdict(measured)
    row: dict[str, Any] = {
        "number": claim.number, "section": claim.section, "statement": claim.statement,
        "paper": claim.paper, "ours": value, "unit": claim.unit, "status": status,
        "reason": reason, "definition": fill(claim.definition, measured),
        "calibrated": claim.calibrated or None,
    }
    ripple = float(measured.get(claim.ripple_only, math.nan)) if claim.ripple_only else math.nan
    row["ours_ripple_only"] = ripple if claim.ripple_only else None
    if claim.seed_range:
        low = float(measured.get(f"seedmin_{claim.seed_range}", math.nan))
        high = float(measured.get(f"seedmax_{claim.seed_range}", math.nan))
        row["seed_range"] = [low, high]
        span = f"{low:+.1f} % to {high:+.1f} %"
    else:
        row["seed_range"], span = None, "n/a"
    note = fill(claim.note, measured).replace("{range}", span).replace("{ripple}", _pct(ripple))
    row["note"] = note if status != "agrees" else None
    return row


def _runs_summary(model: StepRun, bench: StepRun, vib: Vibration, figures: dict[str, Path],
                  out_dir: Path) -> dict[str, Any]:
    def rel(path: Path) -> str:
        try:
            return str(path.relative_to(out_dir))
        except ValueError:
            return str(path)

    return {
        "model": {"recording": rel(model.recording_path), "config": model.config.source,
                  "metrics": model.metrics, "timing": model.timing},
        "bench": {"recording": rel(bench.recording_path), "config": bench.config.source,
                  "metrics": {**bench.metrics, "recording": rel(bench.recording_path)},
                  "timing": bench.timing, **bench.extra},
        "vibration": {"full": stored_summary(vib.full.summary, out_dir),
                      "ripple_only": vib.ripple_only,
                      "context": vib.context},
        "step_load_figures": {key: rel(path) for key, path in figures.items()},
        "vibration_figures": {k: rel(p) for k, p in vib.full.files.items()
                              if k.startswith("fig")},
    }


def _export(out_dir: Path, target: Path) -> None:
    try:
        target.mkdir(parents=True, exist_ok=True)
        for name in EXPORTED_FIGURES:
            shutil.copyfile(out_dir / name, target / Path(name).name)
    except OSError as exc:
        raise InputFileError(target, f"cannot export figures: {exc.strerror}") from None

