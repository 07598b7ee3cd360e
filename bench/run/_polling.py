"""Polling the instruments into the supervisor's readings.

Each tick the loop asks the poller to read the sensor, one slow instrument in turn (the load
controller's status, the brake monitor: ``PollPlan``) and the drive's CAN frames, and to send
the load command. The poller keeps the newest value of each, records every reading
(``RunRecord``), counts the driver errors that outlived their retries (``faults`` in
``summary.json``) and turns what it has into the ``Readings`` the supervisor checks.

Freshness: a sensor sample is fresh when its ``sample_count`` moved, a load-controller status or
brake-monitor reading when its heartbeat (bits 8-15 of ``status``) moved, or, for a device
configured without one (``[rs485.heartbeat]``), when it answered at all; the drive's status
frame when one came within 1.5 ticks, its health frame and heartbeat by their age. A reply
whose counter did not move is counted (``<device>_stale``) and its values are not used.

Every RS485 call of a tick runs under the tick's bus budget (``TickBudget``): the sensor read
and the load command first, the slow read last with what is left, so a slow or dead instrument
is skipped for the tick (counted ``<call>:OutOfTime``) instead of pushing the next one.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from bench.backends.base import EXTRA_SLOT, Backend, PollPlan, TickBudget
from bench.instruments import (
    BRAKE_MONITOR,
    DRIVE,
    LOAD_CONTROLLER,
    ROSTER,
    SENSOR,
    Role,
)
from bench.run._record import RunRecord
from bench.run._supervisor import NONE, READINGS_FIELDS, Readings
from drivers.brake_monitor import BrakeReading
from drivers.errors import DriverError
from drivers.load_controller import LoadStatusReading
from drivers.torque_sensor import RPM_TO_RAD_S
from wire.drive_frames import DriveState
from wire.registers import SensorStatus

DRIVE_STATUS_AGE_TICKS = 1.5  # a drive status within this many ticks is fresh
# A slow instrument's value takes part in the plausibility checks while its fresh reading is at
# most this many ticks old (they are read every other tick; one skipped for the tick's bus
# budget, or a dead one, is left out rather than compared with what the others say now).
PLAUSIBLE_AGE_TICKS = 2.5


@dataclass(frozen=True)
class SensorValues:
    """A fresh sensor sample in the loop's units."""

    torque_nm: float
    speed_rad_s: float
    overrange: bool = False  # the sample's status bit


@dataclass
class Latest:
    """The newest fresh value of each instrument and the counters that tell fresh from stale."""

    slow: dict[str, Any] = field(default_factory=dict)  # slow role key -> its newest fresh one
    supplied: dict[str, dict[str, Any]] = field(default_factory=dict)  # ... its Readings values
    sample_count: int | None = None
    heartbeats: dict[str, tuple[int, float]] = field(default_factory=dict)  # (counter, t)
    last_fresh: set[str] = field(default_factory=set)  # devices whose last reply was fresh
    sensor_answering: bool = True
    drive_status_frames: int = 0
    drive_since: float | None = None  # the drive's clock at the first poll of the run
    drive_ages: tuple[float, float] = (0.0, 0.0)  # (health frame, heartbeat) ages now, s
    fresh: dict[str, bool] = field(default_factory=dict)  # slow instruments, this tick
    fresh_at: dict[str, float] = field(default_factory=dict)  # bench time of the last fresh one


class InstrumentPoller:
    """Reads the backend's instruments, records what they say, counts what fails."""

    def __init__(self, backend: Backend, record: RunRecord, plan: PollPlan, period_s: float, *,
                 setpoint_a: Callable[[], float], bench_time_s: Callable[[], float],
                 budget: TickBudget | None = None,
                 heartbeats: dict[str, bool] | None = None) -> None:
        self.backend = backend
        self.record = record
        self.plan = plan
        self.period_s = period_s
        self.setpoint_a = setpoint_a  # the load controller's current setpoint now (recorded)
        self.bench_time_s = bench_time_s
        self.budget = budget
        self.heartbeats = dict(heartbeats) if heartbeats is not None else dict.fromkeys(
            (r.key for r in ROSTER.heartbeat), True)
        self.latest = Latest()
        self.faults: dict[str, int] = {}
        # the roster's slow roles, once: whether each judges a heartbeat (else any answer is
        # fresh), and whether what it supplies and its freshness are named Readings fields
        # (the supervisor's own checks read them) or go by its key (Readings.supplied, .fresh)
        self._slow = ROSTER.slow
        self._beats = {r.key: r.freshness == "heartbeat" and self.heartbeats.get(r.key, True)
                       for r in self._slow}
        self._named = {r.key: bool(r.supplies) and set(r.supplies) <= READINGS_FIELDS
                       for r in self._slow}
        self._fresh_fields = tuple((r.key, r.fresh_field) for r in self._slow
                                   if r.fresh_field in READINGS_FIELDS)
        self._fresh_keys = tuple(r.key for r in self._slow if r.fresh_field not in READINGS_FIELDS)

    # -- errors -----------------------------------------------------------------------------

    def guarded(self, what: str, call: Callable[..., Any], *args: Any) -> Any:
        """A driver call whose failure is counted (the watchdog decides when it matters)."""
        try:
            return call(*args)
        except DriverError as exc:
            self.count_error(what, exc)
            return None

    def _budgeted(self, what: str, deadline: float | None, call: Callable[..., Any],
                  *args: Any) -> Any:
        if deadline is None:
            return self.guarded(what, call, *args)
        with self.backend.sensor.client.deadline(deadline):
            return self.guarded(what, call, *args)

    def count_error(self, what: str, exc: DriverError) -> None:
        key = f"{what}:{type(exc).__name__}"
        self.faults[key] = self.faults.get(key, 0) + 1
        if self.faults[key] == 1:
            self.record.event(self.bench_time_s(), "warning",
                              f"{what}: {exc} (further ones counted)")

    def count(self, key: str) -> None:
        self.faults[key] = self.faults.get(key, 0) + 1

    def _critical(self) -> float | None:
        return self.budget.critical() if self.budget is not None else None

    # -- the instruments ----------------------------------------------------------------------

    def read_sensor(self, t: float, *, budgeted: bool = True) -> SensorValues | None:
        """One sensor read; the values when the sample is fresh (its counter moved), else None."""
        deadline = self._critical() if budgeted else None
        sample = self._budgeted("sensor_read", deadline, self.backend.sensor.read)
        self.latest.sensor_answering = sample is not None
        if sample is None:
            return None
        fresh = sample.sample_count != self.latest.sample_count
        self.latest.sample_count = sample.sample_count
        if not fresh:
            self.count(f"{SENSOR.key}_stale")
            return None
        self.record.reading(SENSOR, t, sample)
        return SensorValues(sample.torque_nm, sample.speed_rpm * RPM_TO_RAD_S,
                            SensorStatus.OVERRANGE in sample.status)

    def command_load(self, current_a: float) -> None:
        """The host PI's current setpoint to the load controller (within the tick's budget)."""
        self._budgeted("load_controller_write", self._critical(),
                       self.backend.load_controller.set_current, current_a)

    def read_slow(self, t: float, tick: int) -> BrakeReading | None:
        """The slow instrument of this tick, with what is left of the tick's bus budget; the
        brake reading when it was the one read and fresh."""
        which = self.plan.slow[self.plan.slow_index(tick)][0]
        if which == EXTRA_SLOT:  # the [[instruments]]' turn: bench.extra_instruments reads it
            return None
        deadline = self.budget.slow() if self.budget is not None else None
        role = ROSTER.by_poll(which)
        assert role is not None, which
        reading = self.read_role(role, t, deadline)
        return reading if role is BRAKE_MONITOR else None

    def read_role(self, role: Role, t: float, deadline: float | None = None) -> Any:
        """One read of a slow ``role`` (its poll call on its driver, ``<key>_read`` counted when
        it fails): the reading when it answered with a fresh one (kept and recorded), else
        None."""
        assert role.read is not None, role.key  # a slow role has its poll call
        reading = self._budgeted(f"{role.key}_read", deadline, role.read,
                                 getattr(self.backend, role.key))
        beats = self._beats.get(role.key, False)
        if reading is None or not self._fresh(role.key, reading.heartbeat if beats else 0, t,
                                              beats):
            return None
        self.latest.slow[role.key] = reading
        if role.supply is not None:  # what it tells the supervisor, once a reading
            self.latest.supplied[role.key] = role.supply(reading)
        self.record.reading(role, t, reading, self.setpoint_a())
        return reading

    def read_brake_monitor(self, t: float, deadline: float | None = None) -> BrakeReading | None:
        """The brake monitor's reading when it answered with a fresh one, else None."""
        reading: BrakeReading | None = self.read_role(BRAKE_MONITOR, t, deadline)
        return reading

    def read_load_status(self, t: float, deadline: float | None = None) -> LoadStatusReading | None:
        """The load controller's status when it answered with a fresh one, else None."""
        status: LoadStatusReading | None = self.read_role(LOAD_CONTROLLER, t, deadline)
        return status

    def _fresh(self, device: str, heartbeat: int, t: float, beats: bool = True) -> bool:
        """Whether a reply of a slow instrument is fresh (its heartbeat moved, or it has none:
        ``beats`` False); a stale one is counted. A second read at the same bench time (the
        safe sequence reading back what the loop just read) is judged as the first was."""
        if beats:
            previous = self.latest.heartbeats.get(device)
            self.latest.heartbeats[device] = (heartbeat, t)
            if previous is not None and previous[1] == t:
                return heartbeat == previous[0] and device in self.latest.last_fresh
            if previous is not None and heartbeat == previous[0]:
                self.latest.last_fresh.discard(device)
                self.count(f"{device}_stale")
                return False
        self.latest.last_fresh.add(device)
        self.latest.fresh[device] = True
        self.latest.fresh_at[device] = t
        return True

    def read_drive(self, t: float) -> bool:
        """Take the drive's frames in; True when its status is fresh."""
        drive = self.backend.drive
        self.guarded("drive_poll", drive.poll)
        frames = drive.stats.status_frames
        new_frame = frames != self.latest.drive_status_frames
        self.latest.drive_status_frames = frames
        # Fresh: a status frame within 1.5 ticks (real-time jitter may leave one tick without).
        fresh = drive.status_age_s() <= DRIVE_STATUS_AGE_TICKS * self.period_s
        if not fresh and drive.status is not None:  # the stream had started, then stopped
            self.count("drive_status_late")
        if new_frame and drive.status is not None:
            self.record.reading(DRIVE, t, (drive.status, drive.health))
        for power in drive.take_power():
            self.record.drive_power(t, power)
        self._drive_ages()
        return fresh

    def _drive_ages(self) -> None:
        """The ages of the drive's last health frame and heartbeat on the driver's clock (one
        never received counts from the run's first poll)."""
        drive = self.backend.drive
        now = drive.clock()
        since = self.latest.drive_since = now if self.latest.drive_since is None \
            else self.latest.drive_since
        health = drive.health.received_s if drive.health is not None else since
        heartbeat = drive.heartbeat_received_s
        self.latest.drive_ages = (now - health, now - (since if heartbeat is None else heartbeat))

    # -- what the supervisor sees -------------------------------------------------------------

    def readings(self, sensor: SensorValues | None, drive_fresh: bool,
                 late_s: float = 0.0) -> Readings:
        """What the instruments say now: this tick's sensor sample and the newest of the
        others; the slow instruments' freshness is that of the previous tick's read; ``late_s``
        how long after the tick's deadline they are checked (real time)."""
        health = self.backend.drive.health
        fault = 0
        if health is not None and (health.fault or health.state == DriveState.FAULT):
            fault = int(health.fault) or -1
        fresh, self.latest.fresh = self.latest.fresh, {}
        status = self.backend.drive.status
        health_age, heartbeat_age = self.latest.drive_ages
        now, recent_s = self.bench_time_s(), PLAUSIBLE_AGE_TICKS * self.period_s
        slow: dict[str, Any] = {}  # what each slow role's newest fresh reading supplies
        by_key: dict[str, Any] = {}  # ... of a role whose supplies are not Readings fields
        for role in self._slow:
            values = self.latest.supplied.get(role.key)
            if values is None:
                continue
            if now - self.latest.fresh_at[role.key] > recent_s:  # too old to compare
                values = {k: v for k, v in values.items() if k not in role.plausible}
            if self._named[role.key]:
                slow.update(values)
            else:
                by_key[role.key] = values
        for key, name in self._fresh_fields:
            slow[name] = fresh.get(key, False)
        return Readings(
            sensor_fresh=sensor is not None,
            t_s=self.bench_time_s() + late_s,
            late_s=late_s,
            torque_nm=sensor.torque_nm if sensor else math.nan,
            speed_rad_s=sensor.speed_rad_s if sensor else math.nan,
            power_w=sensor.torque_nm * sensor.speed_rad_s if sensor else math.nan,
            sensor_overrange=sensor is not None and sensor.overrange,
            drive_fresh=drive_fresh,
            drive_speed_rad_s=status.speed_rad_s if drive_fresh and status else math.nan,
            drive_health_age_s=health_age,
            drive_heartbeat_age_s=heartbeat_age,
            drive_fault_code=fault,
            motor_temperature_c=health.motor_temperature_c if health else math.nan,
            fresh={key: fresh.get(key, False) for key in self._fresh_keys} if self._fresh_keys
            else NONE,
            supplied=by_key or NONE,
            **slow,
        )
