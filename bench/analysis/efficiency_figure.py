"""The efficiency contour map (1600 x 900, the bench's figure style: ``bench.plotting``):
filled contours of the measured efficiency over speed and torque, each point marked with its
value, the motor's torque-speed envelope drawn when the recording's config has the motor."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from bench.config.schema import Config
from bench.plotting import COLORS, figure, save


def write_contour(table: pd.DataFrame, config: Config | None, path: Path) -> Path | None:
    """Write the map to ``path``; None when fewer than three points were measured (no
    contour), or the points all lie on one line."""
    from matplotlib.tri import Triangulation

    measured = table[table["status"] == "measured"]
    x = measured["speed_rad_s"].to_numpy(dtype=float)
    y = measured["torque_nm"].to_numpy(dtype=float)
    z = 100.0 * measured["efficiency"].to_numpy(dtype=float)
    if x.size < 3 or np.linalg.matrix_rank(np.column_stack((x - x[0], y - y[0]))) < 2:
        return None
    with figure(1) as (fig, (ax,)):
        tri = Triangulation(x, y)
        low, high = np.floor(z.min()), np.ceil(z.max())
        step = 1.0 if high - low <= 25 else 2.0  # one contour per efficiency point (or two)
        levels = np.arange(low, high + step, step)
        filled = ax.tricontourf(tri, z, levels=levels, cmap="viridis")
        lines = ax.tricontour(tri, z, levels=levels, colors="white", linewidths=0.6)
        ax.clabel(lines, fmt="%.1f %%", fontsize=11)
        fig.colorbar(filled, ax=ax, label="efficiency, DC bus to shaft (%)", pad=0.01)
        ax.scatter(x, y, color=COLORS["reference"], s=18, zorder=3,
                   label="measured points (settled, averaged over whole electrical periods)")
        skipped = table[table["status"] != "measured"]
        if len(skipped):
            ax.scatter(skipped["speed_reference_rad_s"], skipped["torque_reference_nm"],
                       marker="x", color="tab:red", s=50, zorder=3,
                       label="points not measured (not settled or no DC bus data)")
        if config is not None and config.motor is not None:
            from sim.losses import envelope_torque_nm

            w = np.linspace(max(1.0, 0.5 * x.min()), 1.1 * x.max(), 200)
            envelope = [envelope_torque_nm(config.motor, config.inverter, config.control,
                                           config.mechanics, float(v)) for v in w]
            ax.plot(w, envelope, color=COLORS["reference"], ls="--", lw=1.2,
                    label="the motor's torque-speed envelope")
        ax.set_xlabel("speed (rad/s)")
        ax.set_ylabel("shaft torque (Nm)")
        ax.set_ylim(0, 1.15 * max(y.max(), 1.0))
        ax.set_title("Efficiency map: shaft power / inverter input power")
        ax.legend(loc="upper right")
        save(fig, path)
    return path
