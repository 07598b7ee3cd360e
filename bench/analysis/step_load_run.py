"""Step-load metrics of a recorded run: from ``/bench/sensor`` and, in simulation, ``/sim/motor``.

A pure-model recording (``bench sim step-load``) has no ``/bench/sensor``: its ``/sim/motor``
(``omega_rad_s``, ``te_nm``) is then the analysed record (:func:`measured_source`).

The protocol parameters come from, in order: explicit arguments, the recorded commands
(``/bench/control`` ``load_reference_nm`` / ``speed_reference_rad_s``), the ``[protocol]`` table of
the recorded configuration, and finally the data itself (the step where the sensor torque last
rises through half-way to the settled load, the load as that settled torque, the reference as
the no-load speed). The analysed record ends at the last protocol tick (the last
``/bench/control`` sample, else ``duration_s``): the safe sequence commanded after it is not part
of the test. ``parameter_sources`` says where each value came from.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from bench.analysis.step_load import LOADED_DELAY_S, NO_LOAD_WINDOW_S, step_load_metrics
from bench.errors import InputFileError
from bench.instruments import SENSOR_SCHEMA
from bench.recording.reader import Recording
from bench.recording.topics import (
    CONTROL,
    CONTROL_SCHEMA,
    SENSOR_SAMPLES,
    SENSOR_SAMPLES_SCHEMA,
    SIM_MOTOR,
    SIM_MOTOR_SCHEMA,
)

SENSOR = SENSOR_SCHEMA.topic
SENSOR_SPEED = SENSOR_SCHEMA.field("speed_rad_s")
SENSOR_TORQUE = SENSOR_SCHEMA.field("torque_nm")
TRUTH_SPEED = SIM_MOTOR_SCHEMA.field("omega_rad_s")  # the paper's Figs. 4-5 plot Te and omega
TRUTH_TORQUE = SIM_MOTOR_SCHEMA.field("te_nm")
CONTROL_LOAD = CONTROL_SCHEMA.field("load_reference_nm")
CONTROL_SPEED = CONTROL_SCHEMA.field("speed_reference_rad_s")
STEP_LOAD_PROTOCOLS = frozenset({"step-load", "sim-step-load"})  # RunInfo.protocol of such runs


@dataclass(frozen=True)
class Source:
    """A topic and its speed and torque fields: what the metrics are computed from."""

    topic: str
    speed: str
    torque: str


SENSOR_SOURCE = Source(SENSOR, SENSOR_SPEED, SENSOR_TORQUE)
# The sensor's own samples at its internal rate ([rs485.samples]): the ripple is in them.
SAMPLES_SOURCE = Source(SENSOR_SAMPLES, SENSOR_SAMPLES_SCHEMA.field("speed_rad_s"),
                        SENSOR_SAMPLES_SCHEMA.field("torque_nm"))
TRUTH_SOURCE = Source(SIM_MOTOR, TRUTH_SPEED, TRUTH_TORQUE)


def has_ground_truth(recording: Recording) -> bool:
    """Whether ``/sim/motor`` has the ground-truth speed and torque fields."""
    truth = recording.topics.get(SIM_MOTOR)
    return truth is not None and TRUTH_SPEED in truth and TRUTH_TORQUE in truth


def measured_source(recording: Recording) -> Source:
    """``/bench/sensor``; without it (a pure-model run) ``/sim/motor`` when that has the fields."""
    if SENSOR not in recording.topics and has_ground_truth(recording):
        return TRUTH_SOURCE
    return SENSOR_SOURCE


def has_samples(recording: Recording) -> bool:
    """Whether the run recorded the sensor's own samples (``/bench/sensor_samples``)."""
    columns = recording.topics.get(SENSOR_SAMPLES)
    return columns is not None and columns["t_s"].size >= 2


@dataclass(frozen=True)
class StepLoadParameters:
    """The protocol values the metrics are measured against, and where each came from."""

    step_time_s: float
    speed_reference_rad_s: float
    load_torque_nm: float
    end_time_s: float  # samples after it (the safe-sequence teardown) are not analysed
    sources: dict[str, str]


def _protocol_table(recording: Recording) -> dict[str, Any]:
    if recording.run is None or not recording.run.config_toml.strip():
        return {}
    try:
        table = tomllib.loads(recording.run.config_toml).get("protocol", {})
    except tomllib.TOMLDecodeError as exc:
        message = f"run metadata config_toml is not TOML: {exc}"
        raise InputFileError(recording.path, message) from None
    return table if isinstance(table, dict) else {}


def _first_crossing(
    t: npt.NDArray[np.float64], values: npt.NDArray[np.float64], level: float
) -> float | None:
    above = np.flatnonzero(values >= level)
    return float(t[above[0]]) if above.size else None


def _last_rise(
    t: npt.NDArray[np.float64], torque: npt.NDArray[np.float64], settled_from: float, load: float
) -> float | None:
    """The sample after the last one below half-way between no load and ``load`` (the step)."""
    baseline = float(np.median(torque[: max(1, torque.size // 10)]))
    level = baseline + 0.5 * (load - baseline)
    below = np.flatnonzero((torque < level) & (t < settled_from))
    if not below.size or below[-1] + 1 >= t.size or load <= baseline:
        return None
    return float(t[below[-1] + 1])


def resolve_parameters(
    recording: Recording,
    *,
    step_time_s: float | None = None,
    speed_reference_rad_s: float | None = None,
    load_torque_nm: float | None = None,
    end_time_s: float | None = None,
) -> StepLoadParameters:
    """Find the step time, speed reference, load torque and protocol end of a recording."""
    source = measured_source(recording)
    sensor = _columns(recording, source)
    control = recording.topics.get(CONTROL, {})
    protocol = _protocol_table(recording)
    sources: dict[str, str] = {}

    def pick(name: str, given: float | None, control_value: float | None) -> float | None:
        for source, value in (("argument", given), (CONTROL, control_value),
                          ("config", protocol.get(name))):
            if value is not None:
                sources[name] = source
                return float(value)
        return None

    control_load = control.get(CONTROL_LOAD)
    control_speed = control.get(CONTROL_SPEED)
    has_load = control_load is not None and control_load.size > 0
    has_speed = control_speed is not None and control_speed.size > 0
    load = pick("load_torque_nm", load_torque_nm,
                float(np.max(control_load)) if control_load is not None and has_load else None)
    speed = pick(
        "speed_reference_rad_s",
        speed_reference_rad_s,
        float(np.median(control_speed)) if control_speed is not None and has_speed else None,
    )
    control_step = None
    if control_load is not None and load:
        control_step = _first_crossing(control["t_s"], control_load, 0.5 * load)
    step = pick("step_time_s", step_time_s, control_step)

    t, torque, speed_data = sensor["t_s"], sensor[source.torque], sensor[source.speed]
    settled_from = t[0] + 0.75 * (t[-1] - t[0])  # without a known step: the last quarter
    if step is not None:
        settled_from = step + LOADED_DELAY_S
    if load is None:
        settled = torque[t >= settled_from]
        load = float(np.median(settled if settled.size else torque))
        sources["load_torque_nm"] = "data"
    if step is None:
        step = _last_rise(t, torque, settled_from, load)
        if step is None:
            message = f"{source.topic}: no load step found in {source.torque}"
            raise InputFileError(recording.path, message)
        sources["step_time_s"] = "data"
    if speed is None:
        window = speed_data[(t >= step - NO_LOAD_WINDOW_S) & (t < step)]
        speed = float(np.median(window if window.size else speed_data))
        sources["speed_reference_rad_s"] = "data"
    control_t = control.get("t_s")
    control_end = float(control_t[-1]) if control_t is not None and control_t.size else None
    end = pick("duration_s", end_time_s, control_end)
    if end is None:
        end = float(t[-1])
        sources["duration_s"] = "data"
    sources["end_time_s"] = sources.pop("duration_s")
    return StepLoadParameters(step, speed, load, end, sources)


def _columns(recording: Recording, source: Source) -> dict[str, npt.NDArray[np.float64]]:
    columns = recording.topics.get(source.topic)
    if columns is None:
        message = (f"no {SENSOR} topic (nor {SIM_MOTOR} with {TRUTH_SPEED}, {TRUTH_TORQUE}): "
                   "not a bench run recording")
        raise InputFileError(recording.path, message)
    missing = [f for f in (source.speed, source.torque) if f not in columns]
    if missing:
        raise InputFileError(recording.path, f"{source.topic}: missing field {', '.join(missing)}")
    if columns["t_s"].size < 2:
        raise InputFileError(recording.path, f"{source.topic}: fewer than 2 samples")
    return columns


def _window(
    columns: dict[str, npt.NDArray[np.float64]], end_time_s: float
) -> dict[str, npt.NDArray[np.float64]]:
    keep = columns["t_s"] <= end_time_s
    return {name: values[keep] for name, values in columns.items()}


def analyze_step_load(recording: Recording, parameters: StepLoadParameters) -> dict[str, Any]:
    """The ``bench analyze`` result: metrics of the :func:`measured_source` at the top level
    (the 100 Hz control input, as the run judged itself), ``sensor_samples`` (the sensor's own
    samples at its internal rate: the ripple figures to quote) and ``ground_truth``
    (``/sim/motor``) beside when the recording has them."""
    source = measured_source(recording)
    measured = _window(_columns(recording, source), parameters.end_time_s)
    kwargs = {
        "step_time_s": parameters.step_time_s,
        "speed_reference_rad_s": parameters.speed_reference_rad_s,
        "load_torque_nm": parameters.load_torque_nm,
    }
    result: dict[str, Any] = {
        "recording": str(recording.path),
        "status": recording.status,
        "recovered": recording.recovered,
        "source": source.topic,
        **step_load_metrics(
            measured["t_s"], measured[source.speed], measured[source.torque], **kwargs
        ),
        "speed_reference_rad_s": parameters.speed_reference_rad_s,
        "load_torque_nm": parameters.load_torque_nm,
        "end_time_s": parameters.end_time_s,
        "parameter_sources": dict(parameters.sources),
    }
    if source == SENSOR_SOURCE and has_samples(recording):  # the ripple is in these
        samples = _window(_columns(recording, SAMPLES_SOURCE), parameters.end_time_s)
        result["sensor_samples"] = {
            "source": SENSOR_SAMPLES,
            **step_load_metrics(samples["t_s"], samples[SAMPLES_SOURCE.speed],
                                samples[SAMPLES_SOURCE.torque], **kwargs),
        }
    if source == SENSOR_SOURCE and has_ground_truth(recording):
        truth = _window(recording[SIM_MOTOR], parameters.end_time_s)
        result["ground_truth"] = {
            "source": SIM_MOTOR,
            **step_load_metrics(truth["t_s"], truth[TRUTH_SPEED], truth[TRUTH_TORQUE], **kwargs),
        }
    return result
