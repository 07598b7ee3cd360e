"""The efficiency map's table and figure, computed from a recording alone (``bench run
efficiency-map`` writes them after the run, ``bench analyze`` recomputes them).

Per window of ``/bench/windows`` (one per grid point the run finished):
- mechanical power: the mean of torque x speed over the sensor's own samples in
  ``[t_start_s, t_end_s)`` (``/bench/sensor_samples``; ``/bench/sensor`` when there are none);
- electrical power, two ways: the mean of the drive's DRIVE_POWER frames whose 10 ms period
  lies in the window (``/bench/drive_power``: V x I of the inverter input, over CAN), and, when
  the bench has a power meter among its ``[[instruments]]`` (a ``power_meter`` profile), the
  mean of its readings in the window (``/bench/instruments/<name>``, RS485), with their
  difference;
- efficiency = mechanical / electrical (ISO 21782-2: shaft power over inverter input power),
  from each source;
- its uncertainty from each instrument's stated accuracy (limits of error, each a rectangular
  u = a / sqrt(3), uncorrelated; docs/efficiency.md): the torque sensor's and the meter's from
  their profiles' ``accuracy``, the drive's (CAN, no profile) and a sensor profile stating none
  from ``[protocol] map_*_accuracy_*``;
- in simulation the world's ``p_shaft_w / p_dc_w`` over the same window: the energies of
  ``/sim/energy`` (cumulative, once a tick, interpolated to the window's ends; ``/sim/motor``
  holds the same powers at 10 kHz but costs seconds to read).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from bench.analysis.map_accuracy import Accuracies, Meter, accuracies, power_meters
from bench.config.schema import Config
from bench.errors import InputFileError
from bench.instruments import DRIVE_POWER_SCHEMA, SENSOR_SCHEMA
from bench.recording.reader import Recording, read_recording
from bench.recording.topics import (
    SENSOR_SAMPLES_SCHEMA,
    SIM_ENERGY_SCHEMA,
    WINDOWS_SCHEMA,
)

FRAME_PERIOD_S = 0.01  # a DRIVE_POWER frame is the mean of the 10 ms before it
ELECTRICAL_SOURCE = "drive DRIVE_POWER over CAN (/bench/drive_power)"
TOPICS = (WINDOWS_SCHEMA.topic, SENSOR_SAMPLES_SCHEMA.topic, SENSOR_SCHEMA.topic,
          DRIVE_POWER_SCHEMA.topic, SIM_ENERGY_SCHEMA.topic)  # what the table reads (+ meters)
COLUMNS = ("index", "speed_reference_rad_s", "torque_reference_nm", "speed_rad_s", "torque_nm",
           "p_electrical_w", "p_mechanical_w", "efficiency", "efficiency_uncertainty",
           "t_start_s", "t_end_s", "settled", "status", "electrical_source",
           "mechanical_source", "p_meter_w", "meter_readings", "efficiency_meter",
           "efficiency_meter_uncertainty", "p_meter_minus_can_w", "p_meter_minus_can_pct",
           "meter_source", "efficiency_truth", "p_dc_truth_w", "p_shaft_truth_w")


def map_topics(recording: Recording) -> tuple[str, ...]:
    """The topics the table reads from a recording (``recording``: its head, any topics):
    ``TOPICS`` and each power meter's."""
    config = recorded_config(recording)
    return (*TOPICS, *(m.topic for m in power_meters(config)))


def _tuples(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    if isinstance(value, dict):
        return {k: _tuples(v) for k, v in value.items()}
    return value


def recorded_config(recording: Recording) -> Config | None:
    """The run's configuration as recorded (None when the recording has none)."""
    if recording.run is None or not recording.run.config_toml.strip():
        return None
    try:
        return Config.model_validate(_tuples(tomllib.loads(recording.run.config_toml)))
    except Exception as exc:  # a recording of another version: one line, not a traceback
        raise InputFileError(recording.path, "its recorded configuration does not load: "
                             f"{str(exc).splitlines()[0]}") from None


def _relative_u(a: Accuracies, torque: float, speed: float) -> float:
    """The mechanical power's relative standard uncertainty (torque and speed)."""
    return math.hypot(a.torque_limit(torque) / math.sqrt(3.0) / torque,
                      a.speed_limit_rad_s(speed) / math.sqrt(3.0) / speed)


def _reads_power(data: dict[str, np.ndarray]) -> bool:
    """Whether an instrument's topic has a power (or a voltage and a current) to average."""
    return Meter.power_field(data) is not None or {"voltage_v", "current_a"} <= set(data)


def _meter_power(meter: Meter, data: dict[str, np.ndarray], t0: float, t1: float
                 ) -> tuple[float, float, int]:
    """The meter's mean power over ``[t0, t1)`` (its fresh, finite readings there: its power
    value, else voltage x current), its relative standard uncertainty, how many readings."""
    t = data["t_s"]
    keep = (t >= t0) & (t < t1)
    if "fresh" in data:
        keep &= data["fresh"] > 0
    field = meter.power_field(data)
    if field is None and not {"voltage_v", "current_a"} <= set(data):
        return math.nan, math.nan, 0
    power = data[field] if field is not None else data["voltage_v"] * data["current_a"]
    keep &= np.isfinite(power)
    n = int(keep.sum())
    if not n:
        return math.nan, math.nan, 0
    means = {name: float(np.mean(data[name][keep])) for name in
             (field,) if field is not None} if field is not None else \
        {name: float(np.mean(data[name][keep])) for name in ("voltage_v", "current_a")}
    mean = float(np.mean(power[keep]))
    return mean, meter.relative_u(means, field), n


def efficiency_table(recording: Recording) -> pd.DataFrame:
    """One row per finished map point (columns: ``COLUMNS``); InputFileError when the
    recording has no map windows."""
    if WINDOWS_SCHEMA.topic not in recording:
        raise InputFileError(recording.path, f"no {WINDOWS_SCHEMA.topic}: not an "
                             "efficiency-map recording")
    config = recorded_config(recording)
    stated = accuracies(config)
    meters = [m for m in power_meters(config) if m.topic in recording
              and _reads_power(recording[m.topic])]
    meter = meters[0] if meters else None
    windows = recording[WINDOWS_SCHEMA.topic]
    if SENSOR_SAMPLES_SCHEMA.topic in recording and \
            recording[SENSOR_SAMPLES_SCHEMA.topic]["t_s"].size:
        mech_topic = SENSOR_SAMPLES_SCHEMA.topic
    else:
        mech_topic = SENSOR_SCHEMA.topic
    mech = recording.topics.get(mech_topic, {})
    power = recording.topics.get(DRIVE_POWER_SCHEMA.topic, {})
    truth = recording.topics.get(SIM_ENERGY_SCHEMA.topic, {})
    rows = []
    for i in range(windows["t_s"].size):
        t0, t1 = float(windows["t_start_s"][i]), float(windows["t_end_s"][i])
        settled = bool(windows["settled"][i])
        row: dict[str, Any] = {
            "index": int(windows["index"][i]),
            "speed_reference_rad_s": float(windows["speed_reference_rad_s"][i]),
            "torque_reference_nm": float(windows["load_reference_nm"][i]),
            "t_start_s": t0, "t_end_s": t1, "settled": settled,
            "electrical_source": ELECTRICAL_SOURCE, "mechanical_source": mech_topic,
            "meter_source": meter.source if meter is not None else None,
        }
        speed = torque = p_mech = p_el = eta = u_eta = math.nan
        truth_eta = p_dc_true = p_shaft_true = math.nan
        p_meter = eta_meter = u_meter = math.nan
        n_meter = 0
        status = "not settled"
        if settled:
            if mech:
                keep = (mech["t_s"] >= t0) & (mech["t_s"] < t1)
                if keep.any():
                    speed = float(np.mean(mech["speed_rad_s"][keep]))
                    torque = float(np.mean(mech["torque_nm"][keep]))
                    p_mech = float(np.mean(mech["torque_nm"][keep] * mech["speed_rad_s"][keep]))
            if power:
                t = power["t_s"]
                keep = (t - FRAME_PERIOD_S >= t0 - 1e-9) & (t <= t1 + 1e-9)
                if keep.any():
                    p_el = float(np.mean(power["power_w"][keep]))
            if truth and truth["t_s"].size >= 2 and truth["t_s"][0] <= t0 and \
                    t1 <= truth["t_s"][-1]:
                e_dc = np.interp((t0, t1), truth["t_s"], truth["e_dc_j"])
                e_shaft = np.interp((t0, t1), truth["t_s"], truth["e_shaft_j"])
                p_dc_true = float(e_dc[1] - e_dc[0]) / (t1 - t0)
                p_shaft_true = float(e_shaft[1] - e_shaft[0]) / (t1 - t0)
                truth_eta = p_shaft_true / p_dc_true
            status = "measured" if math.isfinite(p_el) and math.isfinite(p_mech) else \
                "no electrical power" if not math.isfinite(p_el) else "no mechanical power"
            mech_ok = math.isfinite(p_mech)
            u_mech = _relative_u(stated, torque, speed) if mech_ok else math.nan
            if status == "measured":
                eta = p_mech / p_el
                u_eta = eta * math.hypot(u_mech, stated.drive_relative_u())
            if meter is not None:
                p_meter, u_rel, n_meter = _meter_power(meter, recording[meter.topic], t0, t1)
                if mech_ok and math.isfinite(p_meter) and p_meter != 0:
                    eta_meter = p_mech / p_meter
                    u_meter = eta_meter * math.hypot(u_mech, u_rel)
        row.update(p_meter_w=p_meter, meter_readings=n_meter, efficiency_meter=eta_meter,
                   efficiency_meter_uncertainty=u_meter,
                   p_meter_minus_can_w=p_meter - p_el,
                   p_meter_minus_can_pct=100.0 * (p_meter - p_el) / p_el
                   if math.isfinite(p_el) and p_el != 0 else math.nan)
        row.update(speed_rad_s=speed, torque_nm=torque, p_mechanical_w=p_mech,
                   p_electrical_w=p_el, efficiency=eta, efficiency_uncertainty=u_eta,
                   status=status, efficiency_truth=truth_eta, p_dc_truth_w=p_dc_true,
                   p_shaft_truth_w=p_shaft_true)
        rows.append(row)
    return pd.DataFrame(rows, columns=list(COLUMNS))


def write_efficiency_outputs(mcap: Path, out_dir: Path) -> dict[str, str]:
    """``efficiency.parquet``, ``efficiency_map.png`` and ``efficiency_sweep.rrd`` (the sweep
    in Rerun, ``bench.viewer.sweep``) of a map recording into ``out_dir``."""
    from bench.analysis.efficiency_figure import write_contour

    head = read_recording(mcap, warn=False, topics=())
    recording = read_recording(mcap, warn=False, topics=map_topics(head))
    if WINDOWS_SCHEMA.topic not in recording:
        return {}  # the run ended before its first point: nothing to tabulate
    table = efficiency_table(recording)
    out_dir.mkdir(parents=True, exist_ok=True)
    parquet = out_dir / "efficiency.parquet"
    table.to_parquet(parquet, index=False)
    outputs = {"efficiency_table": str(parquet)}
    png = write_contour(table, recorded_config(recording), out_dir / "efficiency_map.png")
    if png is not None:
        outputs["efficiency_map"] = str(png)
    from bench.viewer.sweep import write_sweep

    rrd = write_sweep(table, out_dir / "efficiency_sweep.rrd")
    if rrd is not None:
        outputs["efficiency_sweep"] = str(rrd)
    return outputs


def summary(table: pd.DataFrame) -> dict[str, Any]:
    """The JSON of ``bench analyze`` for a map: the rows, and the points' counts."""
    records = table.replace({np.nan: None}).to_dict(orient="records")
    measured = table[table["status"] == "measured"]
    diff = (measured["efficiency"] - measured["efficiency_truth"]).abs()
    metered = table[table["efficiency_meter"].notna()]
    meter_diff = (metered["efficiency_meter"] - metered["efficiency_truth"]).abs()
    apart = table["p_meter_minus_can_pct"].abs()
    sources = table["meter_source"].dropna()
    return {
        "efficiency_map": records,
        "points": len(table),
        "points_measured": len(measured),
        "electrical_source": ELECTRICAL_SOURCE,
        "meter_source": str(sources.iloc[0]) if len(sources) else None,
        "points_metered": len(metered),
        "max_abs_error_vs_truth_points": float(100 * diff.max()) if diff.notna().any() else None,
        "meter_max_abs_error_vs_truth_points":
            float(100 * meter_diff.max()) if meter_diff.notna().any() else None,
        "max_abs_meter_minus_can_pct": float(apart.max()) if apart.notna().any() else None,
    }
