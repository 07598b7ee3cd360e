"""Whether a replayed torque trace is sampled fast enough to carry the motor's ripple orders.

The dominant ripple of a PMSM is the 6th electrical order (``6 p omega / 2 pi``: 382 Hz for the
paper's 4 pole pairs at 100 rad/s); a modelled cogging order (per mechanical revolution) can be
higher. A trace sampled below twice the highest of them, or below 1 kHz when the recording does
not say (no stored ``[motor]`` pole pairs, no speed), cannot carry the ripple into the replay.
"""

from __future__ import annotations

import math
import tomllib
from typing import Any

import numpy as np

from bench.instruments import SENSOR_SCHEMA
from bench.recording import Recording
from bench.recording.topics import SIM_MOTOR_SCHEMA
from bench.replay.torque import TORQUE_FIELDS, TRUTH, TorqueTrace

MIN_TORQUE_RATE_HZ = 1000.0


def _stored_config(recording: Recording) -> dict[str, Any]:
    if recording.run is None or not recording.run.config_toml.strip():
        return {}
    try:
        return tomllib.loads(recording.run.config_toml)
    except tomllib.TOMLDecodeError:
        return {}  # the vehicle lookup reports a bad stored config


def _speed_rad_s(recording: Recording, config: dict[str, Any]) -> float | None:
    speed = config.get("protocol", {}).get("speed_reference_rad_s")
    if isinstance(speed, int | float) and speed != 0:
        return abs(float(speed))
    for topic, field in ((SIM_MOTOR_SCHEMA.topic, SIM_MOTOR_SCHEMA.field("omega_rad_s")),
                         (SENSOR_SCHEMA.topic, SENSOR_SCHEMA.field("speed_rad_s"))):
        values = recording.topics.get(topic, {}).get(field)
        if values is not None and np.isfinite(values).any():
            median = float(np.nanmedian(np.abs(values)))
            if median > 0:
                return median
    return None


def highest_ripple_order(recording: Recording) -> tuple[str, float] | None:
    """(name, Hz) of the highest ripple order at the run's speed: the 6th electrical order, or a
    modelled cogging order when higher; None without stored pole pairs or a speed."""
    config = _stored_config(recording)
    pole_pairs = config.get("motor", {}).get("pole_pairs")
    speed = _speed_rad_s(recording, config)
    if not isinstance(pole_pairs, int) or pole_pairs <= 0 or speed is None:
        return None
    orders = [("6th electrical", 6 * pole_pairs)]
    ripple = config.get("ripple", {})
    cogging = ripple.get("cogging_order", 0)
    if isinstance(cogging, int) and cogging > 0 and ripple.get("cogging_amplitude_nm", 0) > 0:
        orders.append((f"cogging ({cogging}/rev)", cogging))
    name, per_rev = max(orders, key=lambda order: order[1])
    return name, per_rev * speed / (2 * math.pi)


def undersampling_warning(recording: Recording, trace: TorqueTrace) -> str | None:
    """One warning line when ``trace`` is sampled below twice the highest ripple order (at least
    1 kHz), suggesting ``--torque truth`` when ``/sim/motor`` has the ground-truth torque."""
    rate_hz = 1.0 / trace.step_s
    order = highest_ripple_order(recording)
    needed_hz = max(MIN_TORQUE_RATE_HZ, 2.0 * order[1] if order else 0.0)
    if rate_hz >= needed_hz:
        return None
    if order is not None and 2.0 * order[1] >= MIN_TORQUE_RATE_HZ:
        why = f"twice the {order[1]:.0f} Hz {order[0]} ripple order"
    else:
        why = f"{MIN_TORQUE_RATE_HZ:.0f} Hz"
        if order is not None:
            why += f" (the {order[0]} ripple order is {order[1]:.0f} Hz)"
    message = (f"{trace.topic} {trace.field} is sampled at {rate_hz:.4g} Hz, below {why}: the "
               "replay cannot carry the torque ripple")
    truth_topic, truth_field = TORQUE_FIELDS[TRUTH]
    if trace.source != TRUTH and truth_field in recording.topics.get(truth_topic, {}):
        message += f"; --torque truth replays {truth_topic} {truth_field}"
    return message
