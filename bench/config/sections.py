"""Configuration tables of the bench itself: backend, RS485 line, CAN bus, limits, protocol."""

from __future__ import annotations

from datetime import date
from typing import Literal

from pydantic import Field, model_validator

from sim.parameters import Section


class TorqueLoopSection(Section):
    """``[bench.torque_loop]``: the host torque PI over the load controller's current loop.

    The output is the load controller's current setpoint (A): feed-forward from the brake's
    torque-current curve plus kp * error + the integral of ki * error, clamped to
    ``[0, max_current_a]`` (default: the brake's rated current) and rate-limited.
    """

    kp_a_per_nm: float = Field(default=0.002, ge=0)
    ki_a_per_nm_s: float = Field(default=0.05, ge=0)
    rate_limit_a_s: float = Field(default=40.0, gt=0)
    max_current_a: float | None = Field(default=None, gt=0)
    feed_forward: bool = True


class Calibration(Section):
    """``[bench.calibration.<instrument>]``: the instrument's calibration certificate."""

    id: str = Field(min_length=1)  # the certificate's number
    due: date  # the date the calibration runs out (TOML date, e.g. 2027-03-31)


class CalibrationTable(Section):
    """``[bench.calibration]``: a calibration per instrument, recorded with every run
    (``docs/catalogue.md``); one past its due date warns, or refuses the run (exit 3) when
    ``[bench] require_calibration = true``."""

    sensor: Calibration | None = None
    load_controller: Calibration | None = None
    brake_monitor: Calibration | None = None
    drive: Calibration | None = None


class BenchSection(Section):
    """``[bench]``: which backend runs the protocol, and how fast the host loop ticks; what
    each run records of the bench (``id``), its device under test and its calibrations."""

    name: str = ""
    description: str = ""
    id: str = ""  # the bench's id in the run catalogue (empty: the name, else the host name)
    dut_model: str = ""  # the model of the device under test
    dut_serial: str | None = None  # a fixed DUT: the hardware backend then needs no --dut
    require_calibration: bool = False  # true: a calibration past its due date refuses the run
    calibration: CalibrationTable = CalibrationTable()
    backend: Literal["sim", "hardware"] = "sim"
    tick_hz: float = Field(default=100.0, gt=0)
    seed: int = Field(default=0, ge=0)
    # Share of each tick the RS485 transactions may take; a faster tick_hz is refused (exit 3).
    bus_budget_fraction: float = Field(default=0.9, gt=0, le=1.0)
    torque_loop: TorqueLoopSection = TorqueLoopSection()


class CatalogueSection(Section):
    """``[catalogue]``: where runs are indexed (``docs/catalogue.md``). ``url``: an SQLAlchemy
    URL (``postgresql+psycopg://user@host/db`` or ``sqlite:///path``); none: the SQLite file
    ``catalogue.sqlite`` beside the run directories. ``BENCH_CATALOGUE`` overrides it."""

    url: str | None = None


class UnitIds(Section):
    """Modbus unit ids of the instruments on the RS485 line."""

    sensor: int = Field(default=1, ge=1, le=247)
    load_controller: int = Field(default=2, ge=1, le=247)
    brake_monitor: int = Field(default=3, ge=1, le=247)


class DeviceLink(Section):
    """``[rs485.sensor]``, ``[rs485.load_controller]``, ``[rs485.brake_monitor]``: the device
    profile of an instrument (a name in ``configs/devices/`` or a path: ``docs/devices.md``),
    and optionally its own unit id, baud rate and parity (default: ``[rs485.units]`` and the
    line's settings)."""

    profile: str | None = None  # None: the emulated instrument's profile
    unit: int | None = Field(default=None, ge=1, le=247)
    baudrate: int | None = Field(default=None, gt=0)
    parity: Literal["N", "E", "O"] | None = None


class HeartbeatSection(Section):
    """``[rs485.heartbeat]``: whether each slow instrument has a heartbeat counter (bits 8-15 of
    its status register, docs/registers.md). One without is supervised by reply age only: a
    frozen device cannot be told from a steady one."""

    load_controller: bool = True
    brake_monitor: bool = True


class SamplesSection(Section):
    """``[rs485.samples]``: the torque sensor's high-rate samples, read from its profile's
    ``[samples]`` buffer every tick and recorded on ``/bench/sensor_samples`` (docs/devices.md).
    ``line = "own"``: on a port of its own (``port`` on hardware; the simulated bench opens a
    second emulated line), at ``baudrate``; ``"shared"``: on the ``[rs485]`` line."""

    enabled: bool = False
    line: Literal["own", "shared"] = "own"
    port: str | None = None  # hardware, line "own": the sensor's second port
    baudrate: int | None = Field(default=None, gt=0)  # None: the [rs485] line's
    parity: Literal["N", "E", "O"] | None = None
    rate_hz: float | None = Field(default=None, gt=0)  # None: the profile's, else [sensor]
    per_read: int | None = Field(default=None, ge=1, le=61)  # None: 2 ticks of samples
    timeout_s: float = Field(default=0.03, gt=0)
    retries: int = Field(default=1, ge=0)  # a lost read is also re-read by the next tick's


class Rs485Section(Section):
    """``[rs485]``: the serial line shared by the sensor, load controller and brake monitor."""

    port: str | None = None  # None on the sim backend: the emulator's pty is used
    baudrate: int = Field(default=115200, gt=0)
    parity: Literal["N", "E", "O"] = "N"
    stopbits: Literal[1, 2] = 1
    bytesize: Literal[7, 8] = 8
    timeout_s: float = Field(default=0.05, gt=0)
    retries: int = Field(default=2, ge=0)
    wire_timing: bool = False
    units: UnitIds = UnitIds()
    turnaround_s: float = Field(default=0.0, ge=0)  # emulated device turnaround (wire timing)
    heartbeat: HeartbeatSection = HeartbeatSection()
    sensor: DeviceLink = DeviceLink()
    load_controller: DeviceLink = DeviceLink()
    brake_monitor: DeviceLink = DeviceLink()
    samples: SamplesSection = SamplesSection()

    def unit_of(self, role: str) -> int:
        """The unit id of ``sensor``, ``load_controller`` or ``brake_monitor``."""
        link: DeviceLink = getattr(self, role)
        return link.unit if link.unit is not None else int(getattr(self.units, role))


class CanSection(Section):
    """``[can]``: the motor drive's bus (python-can interface and channel) and its DBC (a path
    relative to the file that sets it; none: the shipped ``configs/can/motor_drive.dbc``)."""

    interface: str = "virtual"
    channel: str = "iwm-bench"
    bitrate: int = Field(default=500_000, gt=0)
    dbc: str | None = None  # relative to the file that sets it; None: the shipped DBC
    node_id: int = Field(default=1, ge=0, le=15)
    heartbeat_timeout_s: float = Field(default=0.2, gt=0)
    status_timeout_s: float = Field(default=0.1, gt=0)  # host: drive silent longer = not responding
    # Pre-flight (hardware): the drive's first status and health frames within this, else exit 3.
    first_status_timeout_s: float = Field(default=2.0, gt=0)


class LimitsSection(Section):
    """``[limits]``: what the safety supervisor enforces. Freshness limits (``watchdog_ticks``,
    ``<device>_stale_ticks``) are given in ticks of ``[bench] tick_hz``: a run turns each into
    seconds once (its bench plan) and the supervisor decides freshness in seconds; the drive's
    slow frames (``drive_*_stale_s``) are ages in seconds."""

    max_speed_rad_s: float = Field(default=130.0, gt=0)
    max_torque_nm: float = Field(default=150.0, gt=0)
    max_power_w: float = Field(default=15_000.0, gt=0)
    max_brake_temperature_c: float = Field(default=110.0, gt=0)
    max_motor_temperature_c: float = Field(default=140.0, gt=0)
    min_water_flow_l_min: float = Field(default=1.0, ge=0)
    # Freshness, in consecutive ticks without a fresh reading (a reply whose sample or heartbeat
    # counter moved; a drive status frame): more than the device's limit trips the run.
    watchdog_ticks: int = Field(default=5, ge=1)  # the sensor's and the drive's, unless set below
    sensor_stale_ticks: int | None = Field(default=None, ge=1)  # default: watchdog_ticks
    drive_stale_ticks: int | None = Field(default=None, ge=1)  # default: watchdog_ticks
    load_controller_stale_ticks: int = Field(default=20, ge=1)  # read every other tick
    brake_monitor_stale_ticks: int = Field(default=50, ge=1)  # read every other tick
    # The drive's slow frames (DRIVE_STATUS2 and DRIVE_HEARTBEAT, each sent every 0.1 s), by age:
    # none received for longer trips the run.
    drive_health_stale_s: float = Field(default=0.3, gt=0)
    drive_heartbeat_stale_s: float = Field(default=0.3, gt=0)
    # Plausibility: two instruments measuring one quantity disagreeing by more than its band for
    # longer than disagreement_s (on the time the readings were checked) trips, naming both.
    torque_band_nm: float = Field(default=10.0, gt=0)  # sensor vs load controller's torque
    speed_band_rad_s: float = Field(default=10.0, gt=0)  # sensor vs the drive's speed
    brake_current_band_a: float = Field(default=0.1, gt=0)  # load controller vs brake monitor
    disagreement_s: float = Field(default=0.05, gt=0)
    # Real time: a tick whose readings are checked later than this after its deadline trips
    # the run (the host stalled: what it read and would command is that old).
    max_lateness_s: float = Field(default=0.1, gt=0)
    # The load controller's own communications watchdog (register host_timeout), set at the
    # start of every run: no command for this long releases its brake by itself. 0 = off.
    load_controller_host_timeout_s: float = Field(default=0.5, ge=0, le=60)
    # The safe sequence: each step has its own timeout.
    release_timeout_s: float = Field(default=1.0, gt=0)  # load to free-run, brake current 0
    released_current_a: float = Field(default=0.05, gt=0)  # "brake current 0" within this
    release_ramp_s: float = Field(default=0.2, ge=0)  # brake current ramped to 0 over this
    disable_timeout_s: float = Field(default=1.0, gt=0)  # drive disabled
    # Start of a run: a latched load-controller alarm or drive fault refuses the run (exit 4,
    # `bench reset` clears them), unless this clears them itself (logged).
    clear_alarms_at_start: bool = False

    def stale_limit(self, device: str) -> int:
        """The freshness limit of ``device`` (its ``<device>_stale_ticks``; ``watchdog_ticks``
        when that is unset or the device has no key of its own: an instrument added to the
        roster without one)."""
        own: int | None = getattr(self, f"{device}_stale_ticks", None)
        return self.watchdog_ticks if own is None else own

    @model_validator(mode="after")
    def _ramp_fits_its_timeout(self) -> LimitsSection:
        if self.release_ramp_s >= self.release_timeout_s:
            raise ValueError(f"release_ramp_s ({self.release_ramp_s:g} s) must be shorter than "
                             f"release_timeout_s ({self.release_timeout_s:g} s)")
        return self


class ProtocolSection(Section):
    """``[protocol]``: the test to run. The paper's step-load is the default."""

    name: str = "step-load"
    description: str = ""
    speed_reference_rad_s: float = Field(default=100.0, gt=0)
    load_torque_nm: float = Field(default=100.0, ge=0)
    step_time_s: float = Field(default=1.5, ge=0)
    duration_s: float = Field(default=5.0, gt=0)
    torque_tolerance_pct: float = Field(default=2.0, gt=0)
    speed_tolerance_pct: float = Field(default=2.0, gt=0)
    settle_s: float = Field(default=1.0, ge=0)  # acceptance windows start this long after a change
    # load-sweep: one level after another, each held level_duration_s, from step_time_s on
    load_levels_nm: tuple[float, ...] = (25.0, 50.0, 75.0, 100.0)
    level_duration_s: float = Field(default=2.0, gt=0)
    # ramp: from 0 at step_time_s up to load_torque_nm at ramp_rate_nm_s, then held
    ramp_rate_nm_s: float = Field(default=50.0, gt=0)
    tracking_tolerance_nm: float = Field(default=5.0, gt=0)  # ramp: |reference - torque| bound
    # efficiency-map (docs/efficiency.md): the grid, clipped to the motor's envelope and [limits]
    map_speeds_rad_s: tuple[float, ...] = (20.0, 40.0, 60.0, 80.0, 100.0, 120.0)
    map_torques_nm: tuple[float, ...] = (10.0, 30.0, 60.0, 90.0, 120.0)
    map_envelope_margin: float = Field(default=0.95, gt=0, le=1.0)  # of the envelope's torque
    map_ramp_s: float = Field(default=0.3, gt=0)  # speed and load ramped to a point over this
    map_settle_speed_band_rad_s: float = Field(default=0.5, gt=0)
    map_settle_torque_band_nm: float = Field(default=1.0, gt=0)
    map_settle_hold_s: float = Field(default=0.2, gt=0)  # within both bands this long: settled
    map_settle_timeout_s: float = Field(default=2.0, gt=0)  # not settled by then: skipped
    map_average_s: float = Field(default=0.3, gt=0)  # at least; whole electrical periods
    map_brake_pause_c: float = Field(default=95.0, gt=0)  # hotter: pause unloaded before a point
    map_brake_resume_c: float = Field(default=85.0, gt=0)  # the pause ends below this
    map_max_pause_s: float = Field(default=120.0, gt=0)  # cooling time the run allows in all
    # stated accuracies of the instruments (limits of error; u = a / sqrt(3) each)
    # the sensor's, when its device profile states no accuracy (docs/efficiency.md)
    map_torque_accuracy_pct_fs: float = Field(default=0.2, ge=0)  # of the sensor's range_nm
    map_speed_accuracy_rpm: float = Field(default=1.0, ge=0)
    # the drive's DC bus on CAN (a DBC, no device profile)
    map_dc_voltage_accuracy_pct: float = Field(default=0.5, ge=0)  # of reading
    map_dc_current_accuracy_pct: float = Field(default=0.5, ge=0)  # of reading
    # brake-map: the brake current ramped 0 -> brake_current_max_a -> 0 at current_ramp_a_s
    brake_current_max_a: float = Field(default=1.2, gt=0)
    current_ramp_a_s: float = Field(default=0.25, gt=0)

    @model_validator(mode="after")
    def _levels_are_loads(self) -> ProtocolSection:
        if not self.load_levels_nm or any(level < 0 for level in self.load_levels_nm):
            raise ValueError("load_levels_nm must be a non-empty list of loads >= 0 Nm")
        if not self.map_speeds_rad_s or any(not w > 0 for w in self.map_speeds_rad_s):
            raise ValueError("map_speeds_rad_s must be a non-empty list of speeds > 0 rad/s")
        if not self.map_torques_nm or any(not t > 0 for t in self.map_torques_nm):
            raise ValueError("map_torques_nm must be a non-empty list of torques > 0 Nm")
        if self.map_brake_resume_c >= self.map_brake_pause_c:
            raise ValueError("map_brake_resume_c must be below map_brake_pause_c")
        return self
