"""The tick loop: read the sensor and instruments, supervise, run the host PI, command, record.

One loop for both clocks. Tick ``k`` is due at bench time ``k / tick_hz``; on the virtual
clock the backend first brings the simulated world to that time. Each tick:

1. wait for the tick (real time: its deadline; the lateness is recorded, and more than
   ``limits.max_lateness_s`` by the time the readings are checked trips the run),
2. read the sensor; take the drive's CAN frames in (``bench.run._polling``),
3. the supervisor checks limits and freshness; an e-stop signal is checked too,
4. the host PI turns the load reference and the sensor torque into a current setpoint, which is
   written to the load controller; the drive gets its enable + speed command (its heartbeat),
5. one slow instrument in turn (load-controller status, brake monitor) with what is left of the
   tick's bus budget (``TickBudget``): a slow or dead one is skipped, never the next tick late,
6. every reading, command and loop statistic goes to the recording (``bench.run._record``).

Every way out of the loop (end of the schedule, a trip, a signal, an exception) runs the safe
sequence (``bench.run._safe_target``: release the load, then disable the drive), computes the
acceptance checks of a completed run, and finishes the recording with the status and the reason
(``bench.run._result``). A run is ``success`` only when every step of the safe sequence was
confirmed; otherwise it is an abort naming the step, and ``RunResult.warning`` the line telling
the operator what may still be active.

Real time starts warm: the instruments are read once, the drive's frames taken in and the tick's
code paths run once (nothing recorded) before the clock's time base is set, so tick 0 is due
when the loop is ready for it.
"""

from __future__ import annotations

import contextlib
import copy
import sys
import time
import traceback
from collections.abc import Callable, Iterator

import numpy as np

from bench.backends.base import EXTRA_SLOT, Backend, TickBudget
from bench.clocks import Clock
from bench.errors import RunAborted
from bench.protocols import BenchProtocol, Trace, all_passed
from bench.protocols.base import Measured
from bench.recording.recorder import Recorder
from bench.run._plan import RunPlan
from bench.run._polling import InstrumentPoller
from bench.run._record import RunRecord
from bench.run._result import RunResult
from bench.run._safe_target import BenchSafeTarget, LoopState
from bench.run._sample_stream import SampleStream
from bench.run._stop import StopFlag, StopSource
from bench.run._supervisor import (
    VIRTUAL_WALL_FACTOR,
    Supervisor,
    Trip,
    recording_trip,
    run_safe_sequence,
    unconfirmed_warning,
)
from wire.registers import LoadMode

__all__ = ["RunResult", "Runner"]

Progress = Callable[[int, int], None]
REALTIME_SWITCH_INTERVAL_S = 0.0005


@contextlib.contextmanager
def _prompt_thread_switching(enabled: bool) -> Iterator[None]:
    """In real time, make other Python threads (world, emulator, recorder sinks) hand the GIL
    back within 0.5 ms instead of the default 5 ms, so a tick starts near its deadline."""
    previous = sys.getswitchinterval()
    if enabled:
        sys.setswitchinterval(REALTIME_SWITCH_INTERVAL_S)
    try:
        yield
    finally:
        sys.setswitchinterval(previous)


class _Stop(Exception):
    """Leaves the tick loop early with a status and a reason."""

    def __init__(self, reason: str, trip: Trip | None = None) -> None:
        self.reason = reason
        self.trip = trip
        super().__init__(reason)


class Runner:
    """Runs one protocol on one backend with one clock, recording everything."""

    def __init__(self, protocol: BenchProtocol, backend: Backend, clock: Clock,
                 recorder: Recorder, plan: RunPlan, *, progress: Progress | None = None,
                 stop: StopSource | None = None) -> None:
        self.protocol = protocol
        self.schedule = protocol.schedule
        self.backend = backend
        self.clock = clock
        self.recorder = recorder
        recorder.raise_on_storage_fault = False  # read every tick: a trip (recording_trip)
        self.plan = plan
        self.limits = plan.limits
        self.pi = plan.pi
        self.progress = progress
        self.supervisor = Supervisor(plan.limits, period_s=self.schedule.period_s,
                                     stale_limits_s=plan.stale_limits_s)
        self.state = LoopState()
        self.record = RunRecord(recorder)
        self.budget = TickBudget.for_line(backend.sensor.client, plan.poll,
                                          clock.kind == "realtime", self.schedule.period_s,
                                          plan.bus_budget_fraction)
        self.poller = InstrumentPoller(backend, self.record, plan.poll, self.schedule.period_s,
                                       setpoint_a=lambda: self.pi.command_a,
                                       bench_time_s=self.bench_time_s, budget=self.budget,
                                       heartbeats=plan.heartbeats)
        self.safe_target = BenchSafeTarget(backend, self.poller, self.record, clock,
                                           self.schedule, self.pi, self.state,
                                           ramp_s=plan.limits.release_ramp_s,
                                           released_a=plan.limits.released_current_a)
        n = self.schedule.duration_ticks
        self._torque = np.full(n, np.nan)
        self._speed = np.full(n, np.nan)
        self._brake_temperature = np.full(n, np.nan)
        self._load_reference = np.zeros(n)
        # the protocol's further trace columns (TRACE_COLUMNS), from each tick's setpoint
        self._column_names = protocol.TRACE_COLUMNS
        self._columns = [np.full(n, np.nan) for _ in self._column_names]
        self._brake_latest = np.nan  # the brake monitor's last coil temperature
        self._ticks_done = 0
        self._lateness = np.zeros(n)
        self._duration = np.zeros(n)
        # who may stop the run: the session's signal handler (bench run), else nobody but a
        # caller's own thread (StopFlag.request): the loop installs no handler of its own
        self.stop = stop if stop is not None else StopFlag()
        self.stop.on_signal = self._on_signal
        self.samples: SampleStream | None = None
        # [[instruments]]: read on their slow turn (on a line of their own: every tick),
        # supervised every tick
        self.extras = plan.extras

    @property
    def faults(self) -> dict[str, int]:
        """Driver errors and stale readings counted so far (``faults`` in ``summary.json``)."""
        return self.poller.faults

    # -- the run ------------------------------------------------------------------------------

    def run(self) -> RunResult:
        """Run the protocol to its end or to a stop; always ends with the safe sequence and a
        finished recording. Never raises for a bench fault: the result says what happened."""
        wall = time.monotonic()
        status, reason, trip = "abort", "", None
        ticks_done = 0
        escaping: BaseException | None = None
        with _prompt_thread_switching(self.clock.kind == "realtime"):
            try:
                self._begin()
                for tick in range(self.schedule.duration_ticks):  # the longest the run lasts
                    if not self._tick(tick):
                        break  # the protocol is complete
                    ticks_done = self._ticks_done = tick + 1
                status, reason = "success", "completed"
            except _Stop as stop:
                reason, trip = stop.reason, stop.trip
            except BaseException as exc:  # a bug or an unforeseen fault: still stop safely
                if not isinstance(exc, Exception):
                    escaping = exc  # SystemExit and the like: re-raised once all is safe
                reason = f"error: {type(exc).__name__}: {exc}"
                self._event("error", reason)
                self._event("debug", traceback.format_exc(limit=8))
            self._stop_samples()
            if self.extras:  # their own lines' threads: nothing writes after the recording ends
                with contextlib.suppress(Exception):
                    self.extras.stop()
            self._event("info" if status == "success" else "error",
                        f"loop ended after {ticks_done} ticks: {reason}")
            with contextlib.suppress(Exception):  # never in the way of the safe sequence
                self.safe_target.catch_up()
            wall_factor = 1.0 if self.clock.kind == "realtime" else VIRTUAL_WALL_FACTOR
            safe = run_safe_sequence(self.safe_target, self.limits, self._event,
                                     wall_factor=wall_factor)
            self.stop.poll()  # stop requests taken during the safe sequence
        result = RunResult(self.protocol.name, status, reason, ticks_done, safe_sequence=safe,
                           trip=trip)
        if not safe.completed:  # never success (nor fail) while the bench may still be active
            result.status = "abort"
            unsafe = f"safe sequence: {', '.join(safe.unconfirmed)} not confirmed"
            result.reason = unsafe if status == "success" else f"{reason}; {unsafe}"
            result.warning = unconfirmed_warning(safe)
            self._event("error", result.warning or unsafe)
        elif status == "success":
            self._judge(result)
        result.lateness_s = self._lateness[:ticks_done]
        result.tick_duration_s = self._duration[:ticks_done]
        result.faults = dict(self.faults)
        result.bus = {name: s.as_dict() for name, s in self.backend.line_stats().items()}
        result.bus["can"] = dict(vars(self.backend.drive.stats))
        # the closing /bench/loop message: the run's final counters, the safe sequence's too
        with contextlib.suppress(Exception):  # never in the way of finishing the recording
            self._record_loop(self.bench_time_s(), self.state.tick, 0.0, 0.0, False,
                              closing=True)
        result.wall_s = time.monotonic() - wall
        self._finish_recording(result)
        if escaping is not None:
            raise escaping
        return result

    def _finish_recording(self, result: RunResult) -> None:
        """Finish the recording; a storage fault seen only now (the end could not be written,
        the file writer did not finish) makes the run an abort naming it."""
        try:
            self.recorder.finish(result.status, result.reason)
        except RunAborted as exc:  # a recorder that raises all the same
            fault: str | None = str(exc)
        else:
            fault = self.recorder.storage_fault
        if fault is None:
            return
        line = fault if fault.startswith("recording") else f"recording: {fault}"
        if result.status != "abort":
            result.status, result.reason = "abort", line
            result.trip = result.trip or Trip("recording", line)
        elif line not in result.reason:
            result.reason = f"{result.reason}; {line}"

    def trace(self, ticks: int | None = None) -> Trace:
        """The measured record of the run so far (one row per tick)."""
        n = self._ticks_done if ticks is None else ticks
        t = np.arange(n) / self.schedule.tick_hz
        refs = self._load_reference[:n]
        return Trace.from_columns(t, self._torque[:n], self._speed[:n], refs,
                                  self._brake_temperature[:n],
                                  {name: column[:n] for name, column
                                   in zip(self._column_names, self._columns, strict=True)})

    def _judge(self, result: RunResult) -> None:
        trace = self.trace()
        result.metrics = self.protocol.metrics(trace)
        result.checks = self.protocol.acceptance(trace)
        for check in result.checks:
            self._event("info" if check.passed else "warning", f"acceptance: {check.line()}")
        if not all_passed(result.checks):
            failed = [c.name for c in result.checks if not c.passed]
            result.status = "fail"
            result.reason = f"acceptance failed: {', '.join(failed)}"

    def _begin(self) -> None:
        """Configure the load controller (alarms, no ramps, current mode at 0 A), enable the
        drive at the speed reference, start the clock and bench time."""
        lim = self.limits
        load = self.backend.load_controller
        load.set_alarm_limits(lim.max_speed_rad_s, lim.max_torque_nm, lim.max_power_w)
        load.set_ramps(0.0, 0.0)
        self._set_load_watchdog()
        load.command(LoadMode.CURRENT, 0.0)
        self._event("info", f"protocol {self.protocol.name}: {self.schedule.duration_ticks} "
                    f"ticks at {self.schedule.tick_hz:g} Hz on the {self.clock.kind} clock")
        self._warm_up()
        self._start_samples()
        self.backend.start()
        self.clock.start()
        self.state.drive_enabled_command = True

    def _set_load_watchdog(self) -> None:
        """The load controller's own communications watchdog, when its profile has one: its
        brake released by itself should the host fall silent (a stall, a crash, SIGKILL)."""
        load = self.backend.load_controller
        timeout_s = self.limits.load_controller_host_timeout_s
        if load.has_host_timeout():
            load.set_host_timeout(timeout_s)
            self._event("info", f"load controller watchdog: free-run after {timeout_s:g} s "
                        f"without a command" if timeout_s else "load controller watchdog: off")
        else:
            self._event("warning", f"load controller profile {load.own.name} has no "
                        f"host_timeout: a silent host leaves its brake as it was")

    def _warm_up(self) -> None:
        """Every instrument read once, the drive's frames taken in and the tick's code paths run
        once (PI, supervisor, recording fields), on copies: nothing recorded, no state kept."""
        dry = RunRecord(None)
        poller = InstrumentPoller(self.backend, dry, self.poller.plan, self.schedule.period_s,
                                  setpoint_a=lambda: 0.0, bench_time_s=lambda: 0.0,
                                  heartbeats=self.poller.heartbeats)
        sensor = poller.read_sensor(0.0)
        drive_fresh = poller.read_drive(0.0)
        for tick in range(len(poller.plan.slow)):
            poller.read_slow(0.0, tick)
        Supervisor(self.limits, period_s=self.schedule.period_s,
                   stale_limits_s=self.plan.stale_limits_s).check(
            poller.readings(sensor, drive_fresh))
        # the two commands of a tick, as they are before the run: 0 A, the drive disabled
        poller.command_load(0.0)
        poller.guarded("drive_command", self.backend.drive.command, False, 0.0)
        step = copy.deepcopy(self.pi).update(0.0, sensor.torque_nm if sensor else None)
        dry.control(0.0, 0.0, 0.0, step)
        dry.loop(0.0, 0, 0.0, 0.0, True, self.backend.line_stats(), self.backend.drive.stats)
        self.budget.begin(time.perf_counter(), 0.0)

    def _tick(self, tick: int) -> bool:
        """One tick; False (nothing commanded) when the protocol has no setpoint left."""
        self.state.tick = tick
        lateness = self.clock.wait_for(tick)
        started = time.perf_counter()
        self.backend.advance_to(tick)
        t = self.schedule.time_of(tick)
        self.record.ground_truth(self.backend.take_ground_truth())

        poller = self.poller
        self.budget.begin(started, lateness)
        sensor = poller.read_sensor(t)
        if sensor is not None:
            self._torque[tick] = sensor.torque_nm
            self._speed[tick] = sensor.speed_rad_s
        drive_fresh = poller.read_drive(t)

        self.stop.poll()  # a signal handler only counts: its events are written here
        if self.stop.requested:
            message = f"e-stop: {self.stop.requested}"
            self._event("error", message)
            raise _Stop(message, Trip("estop", message))
        # real time: the readings are as old as the tick is late by now (a stall anywhere
        # since the deadline, the reads included)
        late = lateness + time.perf_counter() - started if self.clock.kind == "realtime" else 0.0
        trip = (self.supervisor.check(poller.readings(sensor, drive_fresh, late))
                or recording_trip(self.recorder.storage_fault))
        if trip is not None:
            self._event("error", f"supervisor: {trip.message}")
            raise _Stop(trip.message, trip)

        measured = Measured(t, sensor.torque_nm if sensor else np.nan,
                            sensor.speed_rad_s if sensor else np.nan, self._brake_latest,
                            self.backend.drive.stats.power_frames)
        setpoint = self.protocol.setpoints(tick, measured)
        if setpoint is None:
            return False
        for message in setpoint.events:
            self._event("info", message)
        if setpoint.window is not None:
            self.record.window(t, setpoint.window)
        reference, speed_reference = setpoint.load_nm, setpoint.speed_rad_s
        self.state.speed_reference_rad_s = speed_reference
        if self.schedule.current_segments:  # brake-map: the current itself, no torque reference
            step, reference = self.pi.open_loop(reference), float("nan")
        else:
            step = self.pi.update(reference, sensor.torque_nm if sensor else None)
        self._load_reference[tick] = reference
        if self._columns:
            if len(setpoint.columns) != len(self._columns):
                raise ValueError(f"{self.protocol.name}: a setpoint gives "
                                 f"{len(setpoint.columns)} trace columns, its protocol "
                                 f"declares {len(self._columns)} ({', '.join(self._column_names)})")
            for column, value in zip(self._columns, setpoint.columns, strict=True):
                column[tick] = value
        poller.command_load(step.command_a)
        poller.guarded("drive_command", self.backend.drive.command,
                       self.schedule.drive_enabled(tick), speed_reference)
        brake = poller.read_slow(t, tick)  # last: with what is left of the tick's bus budget
        if brake is not None:
            self._brake_temperature[tick] = brake.coil_temperature_c
            self._brake_latest = brake.coil_temperature_c
        if self.extras:
            if poller.plan.slow[poller.plan.slow_index(tick)][0] == EXTRA_SLOT:
                self.extras.poll(t, self.recorder, self.record.event, self.budget.slow)
            self.extras.poll_own(t, self.recorder, self.record.event, self.budget.slow)
            trip = self.extras.check(t, self.record.event)
            if trip is not None:
                self._event("error", f"supervisor: {trip.message}")
                raise _Stop(trip.message, trip)
        samples = self.samples
        if samples is not None:
            samples.tick(t)
        self.record.control(t, reference, speed_reference, step)
        duration = time.perf_counter() - started
        self._lateness[tick] = lateness
        self._duration[tick] = duration
        self._record_loop(t, tick, lateness, duration, sensor is not None)
        if self.progress is not None:
            self.progress(tick + 1, self.schedule.duration_ticks)
        return True

    def _record_loop(self, t: float, tick: int, lateness: float, duration: float,
                     fresh: bool, *, closing: bool = False) -> None:
        samples = self.samples
        self.record.loop(t, tick, lateness, duration, fresh, self.backend.line_stats(),
                         self.backend.drive.stats,
                         None if samples is None else (samples.received, samples.missed),
                         sum(self.faults.values()), closing)

    # -- the sensor's high-rate samples --------------------------------------------------------

    def _start_samples(self) -> None:
        """The sample stream, when the backend reads the sensor's buffer: on a thread of its own
        in real time when its line is its own (the shared line is read in the tick)."""
        reader = self.backend.samples  # None: no buffer read
        rate_hz = self.plan.samples_rate_hz
        if reader is None or rate_hz is None:
            return
        threaded = self.clock.kind == "realtime" and reader.client is not \
            self.backend.sensor.client
        self.samples = SampleStream(reader, rate_hz, self.record.sensor_samples,
                                    self.poller.count_error, threaded=threaded,
                                    count=self.poller.count, period_s=self.schedule.period_s)

    def _stop_samples(self) -> None:
        if self.samples is not None:
            with contextlib.suppress(Exception):  # never in the way of the safe sequence
                self.samples.close()
            missed = self.samples.missed
            self._event("info" if not missed else "warning",
                        f"sensor samples: {self.samples.received} received, {missed} missed")

    # -- events -------------------------------------------------------------------------------

    def _event(self, level: str, message: str) -> None:
        self.record.event(self.bench_time_s(), level, message)

    def _on_signal(self, name: str, count: int) -> None:
        if count > 1:
            self._event("warning", f"{name} again ({count}): the safe sequence is not skipped")

    def bench_time_s(self) -> float:
        return self.schedule.time_of(self.state.tick)
