"""What a bench run records: one method per topic, each writing its declared schema.

The runner and the instrument poller hand readings over: an instrument's reading is written on
its role's topic by :meth:`RunRecord.reading` (the role's ``record`` gives its fields, so a new
role needs no method here); the field names, their order and their
units are those of ``bench.recording.topics`` (``docs/recording.md``). Events never raise: a
failed recorder must not stop the safe sequence (the failure surfaces when the recording is
finished).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from bench.backends.base import Columns
from bench.instruments import DRIVE_POWER_SCHEMA, Role
from bench.protocols.base import Window
from bench.recording import topics
from bench.recording.recorder import Recorder
from bench.run._control import PiStep
from drivers.motor_drive import DrivePower, DriveStats
from drivers.sensor_samples import NewSamples
from drivers.stats import StatsSnapshot

LOOP_TOTALS = ("transactions", "retries", "timeouts", "crc_errors", "failures")
LOOP_PER_DEVICE = ("transactions", "retries", "timeouts", "crc_errors", "exceptions", "failures",
                   "latency_p50_s", "latency_p99_s")
CAN_RECEIVED = ("status_frames", "health_frames", "heartbeats", "power_frames", "foreign_frames")


def loop_bus_fields(line: dict[str, StatsSnapshot], can: dict[str, int]) -> dict[str, float]:
    """The bus statistics of one ``/bench/loop`` message: ``rs485_<counter>`` summed over the
    line, ``<device>_<counter>`` and ``<device>_latency_p50_s/_p99_s`` per RS485 instrument, and
    ``can_frames_sent`` / ``can_frames_received`` of the drive (docs/recording.md)."""
    fields = {f"rs485_{key}": float(sum(getattr(s, key) for s in line.values()))
              for key in LOOP_TOTALS}
    for device, stats in line.items():
        for key in LOOP_PER_DEVICE:
            fields[f"{device}_{key}"] = float(getattr(stats, key))
    fields["can_frames_sent"] = float(can["commands_sent"])
    fields["can_frames_received"] = float(sum(can[key] for key in CAN_RECEIVED))
    return fields


class RunRecord:
    """The bench topics of one run, written to a :class:`Recorder` (``None``: built and checked,
    then dropped, for the loop's warm-up)."""

    def __init__(self, recorder: Recorder | None) -> None:
        self.recorder = recorder
        self._checked: set[str] = set()

    def _write(self, schema: topics.DeclaredSchema, t_s: float, fields: dict[str, float]) -> None:
        if schema.topic not in self._checked:  # the field set is fixed by the first write
            schema.check(fields)
            self._checked.add(schema.topic)
        if self.recorder is not None:
            self.recorder.write(schema.topic, t_s, **fields)

    def event(self, t_s: float, level: str, message: str) -> None:
        if self.recorder is None:
            return
        with contextlib.suppress(Exception):
            self.recorder.event(t_s, level, message)

    def reading(self, role: Role, t_s: float, reading: Any, setpoint_a: float = math.nan) -> None:
        """One reading of ``role`` on its topic (``role.record`` gives the fields of its
        ``schema``; ``setpoint_a``: the load controller's current setpoint now)."""
        self._write(role.schema, t_s, role.record(reading, setpoint_a))

    def sensor_samples(self, t_s: np.ndarray, samples: NewSamples) -> None:
        """The sensor's new internal samples, one message each, at their bench times."""
        self._write_columns(topics.SENSOR_SAMPLES_SCHEMA, t_s, {
            "torque_nm": samples.torque_nm, "speed_rad_s": samples.speed_rad_s,
            "sample_index": samples.index.astype(np.float64),
        })

    def window(self, t_s: float, window: Window) -> None:
        """A measurement window the protocol declares (written when it has ended)."""
        self._write(topics.WINDOWS_SCHEMA, t_s, {
            "index": float(window.index),
            "speed_reference_rad_s": window.speed_reference_rad_s,
            "load_reference_nm": window.load_reference_nm,
            "t_start_s": window.t_start_s,
            "t_end_s": window.t_end_s,
            "settled": float(window.settled),
        })

    def drive_power(self, t_s: float, power: DrivePower) -> None:
        """One DRIVE_POWER frame (``t_s``: the tick it was taken in; it is the mean of the
        frame period before)."""
        self._write(DRIVE_POWER_SCHEMA, t_s, {
            "dc_bus_v": power.dc_bus_v,
            "dc_bus_current_a": power.dc_bus_current_a,
            "power_w": power.power_w,
            "counter": float(power.counter),
        })

    def control(self, t_s: float, reference_nm: float, speed_reference_rad_s: float,
                step: PiStep) -> None:
        self._write(topics.CONTROL_SCHEMA, t_s, {
            "load_reference_nm": reference_nm,
            "speed_reference_rad_s": speed_reference_rad_s,
            "current_command_a": step.command_a,
            "error_nm": step.error_nm,
            "feed_forward_a": step.feed_forward_a,
            "integral_a": step.integral_a,
            "limited": float(step.limited),
        })

    def loop(self, t_s: float, tick: int, lateness_s: float, duration_s: float, fresh: bool,
             line: dict[str, StatsSnapshot], can: DriveStats,
             samples: tuple[int, int] | None = None, faults_counted: int = 0,
             closing: bool = False) -> None:
        """One tick's timing and bus counters; ``samples``: the sensor samples received and
        missed so far (``sensor_samples_received``, ``sensor_samples_missed``), when read;
        ``faults_counted``: the total of ``summary.json`` ``faults`` so far; ``closing``: the
        message after the safe sequence (the run's final counters), not a tick's."""
        counts = {} if samples is None else {"sensor_samples_received": float(samples[0]),
                                             "sensor_samples_missed": float(samples[1])}
        self._write(topics.LOOP_SCHEMA, t_s, {
            "tick": float(tick), "lateness_s": lateness_s, "duration_s": duration_s,
            "sensor_fresh": float(fresh), **loop_bus_fields(line, vars(can)), **counts,
            "faults_counted": float(faults_counted), "closing": float(closing),
        })

    def ground_truth(self, blocks: Iterable[tuple[str, Columns]]) -> None:
        """Simulation blocks (``/sim/motor``, ``/sim/brake``, ``/sim/realtime``) as they come
        from the backend."""
        for topic, columns in blocks:
            fields = {k: v for k, v in columns.items() if k != "t_s"}
            self._write_columns(topics.SCHEMAS[topic], columns["t_s"], fields)

    def _write_columns(self, schema: topics.DeclaredSchema, t_s: np.ndarray,
                       fields: dict[str, np.ndarray]) -> None:
        if schema.topic not in self._checked:
            schema.check(fields)
            self._checked.add(schema.topic)
        if self.recorder is not None:
            self.recorder.write(schema.topic, t_s, **fields)
