"""``bench fit --plots DIR``: the fits against the data they came from, one PNG each."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bench.errors import InputFileError
from bench.fit.identify import FitResult
from bench.plotting import COLORS, envelope, figure, save

FIGURES = {
    "coast_down": "fit_coast_down.png",
    "brake_map": "fit_brake_map.png",
    "ripple": "fit_ripple_orders.png",
    "losses": "fit_losses.png",
}
VALIDATION_FILE = "fit_validation_{name}.png"  # one per recorded protocol


def write_figures(result: FitResult, out_dir: Path) -> dict[str, Path]:
    """The figures the recordings allow; returns ``{name: path}``."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputFileError(out_dir, f"cannot create plot directory: {exc.strerror}") from None
    written: dict[str, Path] = {}
    curves = result.curves
    if "coast_down" in curves:
        c = curves["coast_down"]
        with figure(1) as (fig, (ax,)):
            ax.plot(*envelope(c["t_s"], c["measured"]), color=COLORS["measured"], lw=0.8,
                    label="sensor samples: speed")
            ax.plot(c["t_fit"], c["fit"], color=COLORS["simulation"], lw=2.0,
                    label="fitted: w' = -(F w + D) / J")
            ax.set(title="Coast-down: speed after the drive is disabled", xlabel="time (s)",
                   ylabel="speed (rad/s)")
            ax.legend(loc="upper right")
            save(fig, written.setdefault("coast_down", out_dir / FIGURES["coast_down"]))
    if "brake_map" in curves:
        c = curves["brake_map"]
        with figure(1, sharex=False) as (fig, (ax,)):
            ax.plot(c["current_a"], c["measured"], ".", ms=2, color=COLORS["measured"],
                    label="sensor torque minus drag")
            ax.plot(c["current_a"], c["fit"], color=COLORS["simulation"], lw=2.0,
                    label="fitted map (play operator: hysteresis)")
            ax.set(title="Brake map: torque against coil current, up and down",
                   xlabel="brake current (A)", ylabel="brake torque (Nm)")
            ax.legend(loc="upper left")
            save(fig, written.setdefault("brake_map", out_dir / FIGURES["brake_map"]))
    if "efficiency_map" in curves:
        c = curves["efficiency_map"]
        with figure(1, sharex=False) as (fig, (ax,)):
            for speed in np.unique(np.round(c["speed_rad_s"])):
                at = np.round(c["speed_rad_s"]) == speed
                line, = ax.plot(c["current_a"][at], c["loss_w"][at], "o", ms=5,
                                label=f"measured P_dc - P_shaft, {speed:g} rad/s")
                ax.plot(c["current_a"][at], c["fit_w"][at], "-", color=line.get_color(), lw=1.5)
            ax.set(title="Losses at the map's points, measured (dots) and the fitted loss model "
                   "(lines)", xlabel="|i| (A peak)", ylabel="losses (W)")
            ax.legend(loc="upper left", fontsize=8)
            save(fig, written.setdefault("losses", out_dir / FIGURES["losses"]))
    rows = result.validation.get("step-load", {}).get("ripple_orders", [])
    if rows:
        with figure(1, sharex=False) as (fig, (ax,)):
            x = np.arange(len(rows))
            ax.bar(x - 0.2, [r["measured_nm"] for r in rows], 0.4, color=COLORS["measured"],
                   label="measured (air gap, from the sensor samples)")
            ax.bar(x + 0.2, [r["model_nm"] for r in rows], 0.4, color=COLORS["simulation"],
                   label="fitted model")
            ax.set_xticks(x, [str(r["mechanical_order"]) for r in rows])
            ax.set(title="Torque-ripple orders, measured and fitted",
                   xlabel="mechanical order", ylabel="amplitude (Nm)")
            ax.legend(loc="upper left")
            save(fig, written.setdefault("ripple", out_dir / FIGURES["ripple"]))
    for name, validation in result.validation.items():
        if f"validation_{name}_speed" not in curves:
            continue
        with figure(2) as (fig, axes):
            for ax, signal, unit in zip(axes, ("speed", "torque"), ("rad/s", "Nm"), strict=True):
                c = curves[f"validation_{name}_{signal}"]
                ax.plot(c["t_s"], c["measured"], color=COLORS["measured"], lw=1.0,
                        label=f"recorded {signal} (sensor)")
                ax.plot(c["t_s"], c["model"], color=COLORS["simulation"], lw=1.0,
                        label=f"fitted model, NRMSE {validation[signal + '_nrmse']:.2%}")
                ax.set(ylabel=f"{signal} ({unit})")
                ax.legend(loc="lower right")
            axes[0].set_title(f"The fitted model given the recorded {name} run's commands")
            axes[-1].set_xlabel("time (s)")
            key = f"validation_{name}"
            save(fig, written.setdefault(key, out_dir / VALIDATION_FILE.format(name=name)))
    return written
