"""PNG plots of a step-load run in the manner of the paper's Figs. 4, 5 and 6 (the shared style
of :mod:`bench.plotting`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from bench.analysis.step_load_run import (
    SAMPLES_SOURCE,
    SENSOR_SOURCE,
    TRUTH_SOURCE,
    StepLoadParameters,
    has_ground_truth,
    has_samples,
    measured_source,
)
from bench.errors import InputFileError
from bench.plotting import COLORS, envelope, figure, mark_level, mark_time, save
from bench.recording.reader import Recording

FIGURE_FILES = {
    "fig4": "fig4_torque.png",
    "fig5": "fig5_speed.png",
    "fig6": "fig6_torque_speed.png",
}
Series = tuple[str, str, np.ndarray, np.ndarray, np.ndarray]  # colour, label, t, speed, torque


def _series(recording: Recording, end_time_s: float) -> list[Series]:
    """Up to the protocol end: the ground truth when present (behind), and the sensor (absent
    from a pure-model recording) on top."""
    sources = []
    if has_ground_truth(recording):
        sources.append(("truth", f"ground truth ({TRUTH_SOURCE.topic})", TRUTH_SOURCE))
    if measured_source(recording) == SENSOR_SOURCE:  # its own samples when it has them
        source = SAMPLES_SOURCE if has_samples(recording) else SENSOR_SOURCE
        sources.append(("measured", f"sensor ({source.topic})", source))
    out = []
    for colour, label, source in sources:
        columns = recording[source.topic]
        keep = columns["t_s"] <= end_time_s
        t, speed, torque = columns["t_s"], columns[source.speed], columns[source.torque]
        out.append((COLORS[colour], label, t[keep], speed[keep], torque[keep]))
    return out


def write_figures(
    recording: Recording, parameters: StepLoadParameters, metrics: dict[str, Any], out_dir: Path
) -> dict[str, Path]:
    """Write Figs. 4-6 into ``out_dir``; returns {fig4|fig5|fig6: path}."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputFileError(out_dir, f"cannot create plot directory: {exc.strerror}") from None
    series = _series(recording, parameters.end_time_s)
    paths = {key: out_dir / name for key, name in FIGURE_FILES.items()}
    load, step = parameters.load_torque_nm, parameters.step_time_s
    _time_plot(
        series, 4, "motor torque (Nm)", f"Fig. 4: motor torque, {load:g} Nm load step at "
        f"{step:g} s", load, f"load torque {load:g} Nm", step, paths["fig4"],
    )
    _time_plot(
        series, 3, "motor speed (rad/s)", f"Fig. 5: motor speed, {load:g} Nm load step at "
        f"{step:g} s", parameters.speed_reference_rad_s,
        f"speed reference {parameters.speed_reference_rad_s:g} rad/s", step, paths["fig5"],
    )
    _torque_speed_plot(series, metrics, load, paths["fig6"])
    return paths


def _time_plot(
    series: list[Series],
    column: int,
    ylabel: str,
    title: str,
    reference: float,
    reference_label: str,
    step_time_s: float,
    path: Path,
) -> None:
    with figure() as (fig, (ax,)):
        for item in series:
            ax.plot(*envelope(item[2], item[column]), color=item[0], label=item[1])
        mark_level(ax, reference, reference_label)
        mark_time(ax, step_time_s, f"load step at {step_time_s:g} s")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.legend(loc="best")
        _save(fig, path)


def _torque_speed_plot(series: list[Series], metrics: dict[str, Any], load: float,
                       path: Path) -> None:
    with figure() as (fig, (ax,)):
        for colour, label, _, speed, torque in series:
            ax.plot(torque, speed, color=colour, lw=0.7, label=label)
        for name in ("a", "b"):
            point = metrics[f"point_{name}"]
            x, y = point["torque_nm"], point["speed_rad_s"]
            if np.isfinite(x) and np.isfinite(y):
                ax.plot([x], [y], "o", color="k", markersize=9)
                ax.annotate(name.upper(), (x, y), textcoords="offset points", xytext=(8, 6))
        ax.set_xlabel("motor torque (Nm)")
        ax.set_ylabel("motor speed (rad/s)")
        ax.set_title("Fig. 6: mechanical characteristic, working point A (no load) to B "
                     f"({load:g} Nm)")
        ax.legend(loc="best")
        _save(fig, path)


def _save(fig: Any, path: Path) -> None:
    try:
        save(fig, path)
    except OSError as exc:
        raise InputFileError(path, f"cannot write plot: {exc.strerror}") from None
