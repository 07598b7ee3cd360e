"""Figs. 4-6 as the paper draws them: simulation and experimental curves on the same axes
(the shared style of :mod:`bench.plotting`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bench.paper.runs import StepRun
from bench.plotting import COLORS, envelope, figure, mark_level, mark_time, save

FIGURE_FILES = {
    "fig04": "fig04_torque.png",
    "fig05": "fig05_speed.png",
    "fig06": "fig06_torque_speed.png",
}
# (source, line width); drawn in this order: the ground truth behind, the simulation on top
_ORDER = (("truth", 0.6), ("measured", 1.4), ("simulation", 1.6))
# What each source is, per quantity: Fig. 5 plots a speed, so its legend says so.
_LABELS = {
    "torque_nm": {"truth": "simulated bench, ground truth (air-gap torque Te)",
                  "measured": "experiment: simulated bench, torque sensor",
                  "simulation": "simulation: pure motor model (air-gap torque Te)"},
    "speed_rad_s": {"truth": "simulated bench, ground truth (rotor speed ω)",
                    "measured": "experiment: simulated bench, speed sensor",
                    "simulation": "simulation: pure motor model (rotor speed ω)"},
}


def _curves(model: StepRun, bench: StepRun) -> list[tuple[str, float, dict[str, np.ndarray]]]:
    data = {"truth": bench.truth_curves, "measured": bench.curves, "simulation": model.curves}
    return [(source, lw, curves) for source, lw in _ORDER
            if (curves := data[source]) is not None]


def write_step_load_figures(model: StepRun, bench: StepRun, out_dir: Path) -> dict[str, Path]:
    """Write Figs. 4 (torque), 5 (speed) and 6 (torque-speed); returns {fig04|fig05|fig06: path}."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {key: out_dir / name for key, name in FIGURE_FILES.items()}
    protocol = model.config.config.protocol
    assert protocol is not None
    step = float(bench.metrics["step_time_s"])
    load, reference = protocol.load_torque_nm, protocol.speed_reference_rad_s
    for key, column, ylabel, title, level, level_label in (
        ("fig04", "torque_nm", "motor torque (Nm)", "Fig. 4: motor torque", load,
         f"load torque {load:g} Nm"),
        ("fig05", "speed_rad_s", "motor speed (rad/s)", "Fig. 5: motor speed", reference,
         f"speed reference {reference:g} rad/s"),
    ):
        with figure() as (fig, (ax,)):
            for source, lw, data in _curves(model, bench):
                ax.plot(*envelope(data["t_s"], data[column]), color=COLORS[source], lw=lw,
                        label=_LABELS[column][source])
            mark_level(ax, level, level_label)
            mark_time(ax, step, f"load step at {step:g} s")
            ax.set_xlabel("time (s)")
            ax.set_ylabel(ylabel)
            ax.set_title(f"{title}, simulation and experiment, {load:g} Nm load step at "
                         f"{step:g} s")
            ax.legend(loc="lower right" if key == "fig05" else "center right")
            save(fig, paths[key])
    with figure() as (fig, (ax,)):
        for source, lw, data in _curves(model, bench):
            late = data["t_s"] >= 0.6 * step  # from the no-load working point on
            ax.plot(data["torque_nm"][late], data["speed_rad_s"][late], color=COLORS[source],
                    lw=min(lw, 0.8), label=_LABELS["torque_nm"][source].split(" (")[0])
        for run, source in ((model, "simulation"), (bench, "measured")):
            for point, name in (("point_a", "A"), ("point_b", "B")):
                p = run.metrics[point]
                ax.plot(p["torque_nm"], p["speed_rad_s"], "o", color=COLORS[source], ms=9)
                ax.annotate(name, (p["torque_nm"], p["speed_rad_s"]),
                            textcoords="offset points", xytext=(8, 6))
        ax.set_xlabel("motor torque (Nm)")
        ax.set_ylabel("motor speed (rad/s)")
        ax.set_title("Fig. 6: mechanical characteristic, working point A (no load) to B "
                     f"({load:g} Nm)")
        ax.legend(loc="lower left")
        save(fig, paths["fig06"])
    return paths
