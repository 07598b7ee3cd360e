"""Figures of catalogued runs: speed and torque of one or more runs over bench time."""

from __future__ import annotations

import io
import warnings
from collections.abc import Sequence
from pathlib import Path

from bench.instruments import SENSOR_SCHEMA
from bench.plotting import figure, save
from bench.recording.reader import read_recording
from bench.recording.topics import CONTROL


def speed_torque(recordings: Sequence[tuple[str, Path]], out: Path | io.BytesIO,
                 title: str = "Speed and torque") -> None:
    """Speed (rad/s) above torque (Nm) from ``/bench/sensor`` of each ``(label, recording)``,
    overlaid; the load reference of a single run is drawn too. Written as PNG to ``out``."""
    with figure(2) as (fig, (speed_ax, torque_ax)):
        for label, path in recordings:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                rec = read_recording(path, warn=False)
            if SENSOR_SCHEMA.topic not in rec:
                continue
            sensor = rec[SENSOR_SCHEMA.topic]
            speed_ax.plot(sensor["t_s"], sensor["speed_rad_s"], lw=1.0, label=f"{label}: speed")
            torque_ax.plot(sensor["t_s"], sensor["torque_nm"], lw=1.0, label=f"{label}: torque")
            if len(recordings) == 1 and CONTROL in rec:
                control = rec[CONTROL]
                torque_ax.plot(control["t_s"], control["load_reference_nm"], ls="--", lw=0.9,
                               label="load reference")
        speed_ax.set_title(title)
        speed_ax.set_ylabel("speed (rad/s)")
        torque_ax.set_ylabel("torque (Nm)")
        torque_ax.set_xlabel("bench time (s)")
        for ax in (speed_ax, torque_ax):
            ax.legend(loc="best")
        if isinstance(out, Path):
            save(fig, out)
        else:
            fig.savefig(out, format="png", dpi=fig.dpi)
