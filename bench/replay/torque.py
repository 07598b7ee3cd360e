"""The torque trace a replay starts from, read from a recording (never from private state).

``sensor`` is what the bench measured: the sensor's own samples (``/bench/sensor_samples``
``torque_nm``, at its internal rate: the ripple is in them) when the run read them, else the
host's 100 Hz polls (``/bench/sensor``, too slow for the ripple); ``truth`` is the simulated
motor's electromagnetic torque (``/sim/motor`` ``te_nm``, at the control rate), present only in
recordings of the simulated bench.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from bench.config import DEFAULT_VEHICLE_CONFIG, Document, apply_overrides, load_config, validate
from bench.config.document import display_path
from bench.config.schema import SENSOR_TABLE
from bench.errors import InputFileError
from bench.instruments import SENSOR, SENSOR_SCHEMA
from bench.recording import Recording
from bench.recording.topics import SENSOR_SAMPLES_SCHEMA, SIM_MOTOR_SCHEMA
from bench.replay.air_gap import AirGapCorrection, air_gap_torque
from sim.parameters import SensorParameters
from sim.quarter_car import QuarterCarParams

TorqueSource = str  # one of TORQUE_SOURCES
MEASURED: TorqueSource = SENSOR.key  # what the torque sensor measured (``--torque sensor``)
TRUTH: TorqueSource = "truth"  # the simulated motor's air-gap torque (``--torque truth``)
TORQUE_SOURCES: tuple[TorqueSource, ...] = (MEASURED, TRUTH)
# source -> (topic, field)
TORQUE_FIELDS: dict[str, tuple[str, str]] = {
    MEASURED: (SENSOR_SCHEMA.topic, SENSOR_SCHEMA.field("torque_nm")),
    TRUTH: (SIM_MOTOR_SCHEMA.topic, SIM_MOTOR_SCHEMA.field("te_nm")),
}

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class TorqueTrace:
    """A torque record: bench time (s) and torque (Nm), with where it came from."""

    t_s: FloatArray
    torque_nm: FloatArray
    source: TorqueSource
    topic: str
    field: str
    dropped_samples: int = 0  # non-finite samples left out
    correction: str | None = None  # how the sensor's samples were turned into air-gap torque
    gap_samples: int = 0  # samples missing from the sensor's record (interpolated over here)

    @property
    def step_s(self) -> float:
        """The median sample step of the record."""
        return float(np.median(np.diff(self.t_s)))


def default_torque_source(recording: Recording) -> TorqueSource:
    """``sensor``, unless the recording has no ``/bench/sensor`` but a ``/sim/motor`` (a
    pure-model recording of ``bench sim step-load``): then its ground truth, as ``bench analyze``
    does."""
    return TRUTH if SENSOR_SCHEMA.topic not in recording and SIM_MOTOR_SCHEMA.topic in \
        recording else MEASURED


def recorded_torque(recording: Recording, source: TorqueSource) -> TorqueTrace:
    """The torque of ``source`` from a recording; ``InputFileError`` (exit 3) when the topic or
    field is missing or fewer than two finite, time-ordered samples remain."""
    if source not in TORQUE_FIELDS:
        raise ValueError(f"torque source {source!r} is not one of {', '.join(TORQUE_SOURCES)}")
    topic, field = TORQUE_FIELDS[source]
    if source == MEASURED and SENSOR_SAMPLES_SCHEMA.topic in recording:
        topic, field = SENSOR_SAMPLES_SCHEMA.topic, SENSOR_SAMPLES_SCHEMA.field("torque_nm")
    path = recording.path
    if topic not in recording:
        hint = " (ground truth exists only in simulated runs; try --torque sensor)" \
            if source == TRUTH else ""
        raise InputFileError(path, f"no {topic} topic: cannot replay the {source} torque{hint}")
    columns = recording[topic]
    if field not in columns:
        raise InputFileError(path, f"{topic} has no field {field}")
    t = np.asarray(columns["t_s"], dtype=np.float64)
    torque = np.asarray(columns[field], dtype=np.float64)
    finite = np.isfinite(t) & np.isfinite(torque)
    t, torque = t[finite], torque[finite]
    if t.size < 2:
        raise InputFileError(path, f"{topic}.{field}: fewer than 2 finite samples ({t.size})")
    keep = np.concatenate([[True], np.diff(t) > 0])  # a repeated time stamp keeps its first value
    if not np.all(np.diff(t[keep]) > 0):
        raise InputFileError(path, f"{topic}.{field}: sample times are not increasing")
    trace = TorqueTrace(
        t_s=t[keep], torque_nm=torque[keep], source=source, topic=topic, field=field,
        dropped_samples=int((~finite).sum() + (~keep).sum()),
    )
    if topic == SENSOR_SAMPLES_SCHEMA.topic:
        return _air_gap_from_samples(recording, trace, columns)
    return trace


def _air_gap_from_samples(recording: Recording, trace: TorqueTrace,
                          columns: dict[str, npt.NDArray[Any]]) -> TorqueTrace:
    """The sensor's samples as air-gap torque (``bench.replay.air_gap``), on the uniform grid of
    their index (missing indices interpolated and counted), corrected with the stored config's
    rotor inertia (stiff coupling) and sensor bandwidth where it has them."""
    index = np.asarray(columns[SENSOR_SAMPLES_SCHEMA.field("sample_index")], dtype=np.float64)
    t_all = np.asarray(columns["t_s"], dtype=np.float64)
    speed_all = np.asarray(columns[SENSOR_SAMPLES_SCHEMA.field("speed_rad_s")], dtype=np.float64)
    ok = np.isfinite(index) & np.isfinite(t_all) & np.isin(t_all, trace.t_s)
    index, t_all, speed_all = index[ok], t_all[ok], speed_all[ok]
    if index.size < 2 or not np.all(np.diff(index) > 0):
        return trace
    full = np.arange(index[0], index[-1] + 1)
    step = float((t_all[-1] - t_all[0]) / (index[-1] - index[0]))
    torque = np.interp(full, index, trace.torque_nm)
    speed = np.interp(full, index, speed_all) if np.all(np.isfinite(speed_all)) else \
        np.full(full.size, np.nan)
    correction = _correction(recording)
    te = air_gap_torque(step, torque, speed, correction)
    return TorqueTrace(t_s=t_all[0] + (full - index[0]) * step, torque_nm=te,
                       source=trace.source, topic=trace.topic, field=trace.field,
                       dropped_samples=trace.dropped_samples,
                       correction=f"air-gap torque from the shaft torque: "
                                  f"{correction.describe()}",
                       gap_samples=int(full.size - index.size))


def _correction(recording: Recording) -> AirGapCorrection:
    stored = _stored_tables(recording)
    motor, sensor = stored.get("motor"), stored.get(SENSOR_TABLE)
    mechanics = stored.get("mechanics") or {}
    stiff = not isinstance(mechanics, dict) or mechanics.get("coupling", "stiff") == "stiff"
    inertia = motor.get("inertia_kg_m2") if isinstance(motor, dict) and stiff else None
    bandwidth = sensor.get("bandwidth_hz", SensorParameters().bandwidth_hz) \
        if isinstance(sensor, dict) else None
    return AirGapCorrection(float(inertia) if isinstance(inertia, int | float) else None,
                            float(bandwidth) if isinstance(bandwidth, int | float) else None)


def _stored_tables(recording: Recording) -> dict[str, Any]:
    if recording.run is None or not recording.run.config_toml.strip():
        return {}
    try:
        return tomllib.loads(recording.run.config_toml)
    except tomllib.TOMLDecodeError as exc:
        raise InputFileError(recording.path, f"stored config is not valid TOML: {exc}") from None


def vehicle_for_replay(
    recording: Recording, vehicle_file: Path | None = None, overrides: tuple[str, ...] = ()
) -> tuple[QuarterCarParams, str]:
    """The quarter car to replay into and where it came from: ``vehicle_file`` when given, else
    the ``[vehicle]`` table of the configuration stored in the recording, else the paper's
    Table 2 (``configs/vehicle/paper.toml``); then the ``--set vehicle.*`` overrides. A bad
    table is a ``ConfigError`` naming its source and key (exit 3)."""
    stored = None if vehicle_file is not None else _stored_vehicle_table(recording)
    if stored is None:
        path = vehicle_file or DEFAULT_VEHICLE_CONFIG
        loaded = load_config([path], overrides, require=("vehicle",))
        vehicle, source = loaded.config.vehicle, display_path(path)
    else:
        doc = Document()  # errors name the file; the summary says where in it
        doc.merge({"vehicle": stored}, f"{display_path(recording.path)} (stored config)")
        vehicle = validate(apply_overrides(doc, overrides)).vehicle
        source = "the recording's stored config"
    assert vehicle is not None
    return QuarterCarParams.from_vehicle(vehicle), source


def _stored_vehicle_table(recording: Recording) -> dict[str, Any] | None:
    table = _stored_tables(recording).get("vehicle")
    return table if isinstance(table, dict) else None
