"""The bench's fixed instruments, one ``Role`` each, in one ``ROSTER``.

A role is everything the rest of ``bench`` knows about one instrument: the key it goes by in the
configuration (``[rs485.<key>]``, ``rs485.units.<key>``, ``limits.<key>_stale_ticks``), its
profile role and driver, how the loop polls it and how often, how a fresh reading is told from a
stale one and for how long a stale one is tolerated (in seconds), the topic its readings are
recorded on, the fields it gives the supervisor, and the device name faults are injected on.

Everything that names the instruments (the drivers a backend builds, identify, the line
statistics, the poll plan, the freshness checks, doctor, the recording topics' sources, the
Rerun layout) iterates ``ROSTER``; a new instrument kind is one more entry here (with its
profile, driver and emulator).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

from bench.config.sections import LimitsSection
from bench.recording import topics
from drivers.brake_monitor import BrakeMonitor
from drivers.load_controller import LoadController
from drivers.motor_drive import MotorDrive
from drivers.torque_sensor import TorqueSensor
from wire.registers import AlarmCause, LoadStatus
from wire.timing import TransactionSize

Freshness = Literal["counter", "heartbeat", "reply_age"]
Cadence = Literal["every_tick", "slow", "stream"]


@dataclass(frozen=True)
class Role:
    """One instrument of the bench, as everything in ``bench`` sees it."""

    key: str  # the config's name of it: [rs485.<key>], rs485.units.<key>, limits.<key>_stale_*
    label: str  # how the operator calls it (messages, Rerun series)
    driver: type[Any]  # the host-side driver class (``drivers``)
    profile_role: str | None  # its ``wire.profiles`` role (None: not a Modbus profile)
    cadence: Cadence  # every tick, one slow turn in the rotation, or a frame stream (CAN)
    poll: str  # the poll plan's name of its read (the line budget's lines)
    freshness: Freshness  # a counter that moves, a heartbeat in its status, or a reply's age
    fresh: str  # what a fresh reading of it is (the watchdog's message)
    fresh_field: str  # the supervisor's Readings field saying it was fresh this tick
    schema: topics.DeclaredSchema  # the topic its readings are recorded on
    supplies: tuple[str, ...]  # the supervisor's Readings fields it fills
    fault_device: str  # the ``[[faults]]`` device its emulator answers to
    heartbeat_configurable: bool = False  # [rs485.heartbeat] <key> = false: any answer is fresh
    emulated_layout_only: bool = False  # the simulated bench emulates its own layout only
    read_size: Callable[[Any], tuple[TransactionSize, ...]] | None = None  # driver -> its reads
    read: Callable[[Any], Any] | None = None  # its poll call: driver -> one reading
    views: tuple[tuple[str, str], ...] = ()  # (Rerun panel, field of its topic) it shows in
    series: str = ""  # its topics' source in Rerun's series names ("<series>: <field>")
    # a slow role's fresh reading -> its ``supplies`` (the supervisor's Readings fields), and
    # those of them compared with the other instruments only while the reading is recent
    supply: Callable[[Any], dict[str, Any]] | None = None
    plausible: tuple[str, ...] = ()
    also_records: tuple[topics.DeclaredSchema, ...] = ()  # further topics of its readings

    @property
    def rs485(self) -> bool:
        return self.profile_role is not None

    @property
    def topics(self) -> tuple[str, ...]:
        """The topics its readings are recorded on (its ``schema``'s first)."""
        return (self.schema.topic, *(s.topic for s in self.also_records))

    def stale_limit_s(self, limits: LimitsSection, period_s: float) -> float:
        """How long it may go without a fresh reading, in seconds: the config gives it in ticks
        of ``period_s`` (``limits.<key>_stale_ticks``, else ``limits.watchdog_ticks``)."""
        return limits.stale_limit(self.key) * period_s


def _load_controller_supplies(status: Any) -> dict[str, Any]:
    """A load-controller status as the supervisor sees it: its alarm named by its cause (or
    "unspecified"), its e-stop input, its measured torque and brake current."""
    alarm = ""
    if LoadStatus.ALARM in status.status:
        cause = status.alarm_cause
        alarm = cause.name.lower() if cause != AlarmCause.NONE else "unspecified"
    return {"load_alarm": alarm, "load_estop": LoadStatus.ESTOP in status.status,
            "load_torque_nm": status.measured_torque_nm, "brake_current_a": status.brake_current_a}


def _brake_monitor_supplies(brake: Any) -> dict[str, Any]:
    """A brake-monitor reading as the supervisor sees it: coil current and temperature, flow."""
    return {"coil_current_a": brake.coil_current_a,
            "brake_temperature_c": brake.coil_temperature_c,
            "water_flow_l_min": brake.water_flow_l_min}


SENSOR = Role(
    key="sensor", label="torque sensor", driver=TorqueSensor, profile_role="torque_sensor",
    cadence="every_tick", poll="sensor read", freshness="counter",
    fresh="fresh sensor sample", fresh_field="sensor_fresh", schema=topics.SENSOR_SCHEMA,
    supplies=("torque_nm", "speed_rad_s", "power_w", "sensor_overrange"),
    fault_device="sensor", read_size=lambda driver: driver.read_plan(),
    read=lambda driver: driver.read(), views=(("speed", "speed_rad_s"), ("torque", "torque_nm")),
    series="sensor")
LOAD_CONTROLLER = Role(
    key="load_controller", label="load controller", driver=LoadController,
    profile_role="load_controller", cadence="slow", poll="load-controller status read",
    freshness="heartbeat", fresh="fresh load controller status",
    fresh_field="load_controller_fresh", schema=topics.LOAD_CONTROLLER_SCHEMA,
    supplies=("load_alarm", "load_estop", "load_torque_nm", "brake_current_a"),
    fault_device="load_controller", heartbeat_configurable=True, emulated_layout_only=True,
    read_size=lambda driver: (driver.STATUS_SIZE,), read=lambda driver: driver.read_status(),
    views=(("torque", "measured_torque_nm"), ("brake current", "brake_current_a")),
    series="load controller", supply=_load_controller_supplies,
    plausible=("load_torque_nm", "brake_current_a"))
BRAKE_MONITOR = Role(
    key="brake_monitor", label="brake monitor", driver=BrakeMonitor,
    profile_role="brake_monitor", cadence="slow", poll="brake-monitor read",
    freshness="heartbeat", fresh="fresh brake monitor reading",
    fresh_field="brake_monitor_fresh", schema=topics.BRAKE_SCHEMA,
    supplies=("coil_current_a", "brake_temperature_c", "water_flow_l_min"),
    fault_device="brake_monitor", heartbeat_configurable=True, emulated_layout_only=True,
    read_size=lambda driver: (driver.READ_SIZE,), read=lambda driver: driver.read(),
    views=(("brake current", "coil_current_a"), ("temperature", "coil_temperature_c"),
           ("temperature", "water_inlet_c"), ("temperature", "water_outlet_c")),
    series="brake monitor", supply=_brake_monitor_supplies, plausible=("coil_current_a",))
DRIVE = Role(
    key="drive", label="motor drive", driver=MotorDrive, profile_role=None, cadence="stream",
    poll="drive frames", freshness="reply_age", fresh="drive status on CAN",
    fresh_field="drive_fresh", schema=topics.MOTOR_SCHEMA,
    supplies=("drive_speed_rad_s", "drive_health_age_s", "drive_heartbeat_age_s",
              "drive_fault_code", "motor_temperature_c"),
    fault_device="drive", views=(("speed", "speed_rad_s"), ("torque", "torque_nm")),
    series="drive", also_records=(topics.DRIVE_POWER_SCHEMA,))

ROSTER: tuple[Role, ...] = (SENSOR, LOAD_CONTROLLER, BRAKE_MONITOR, DRIVE)
RS485_ROLES: tuple[Role, ...] = tuple(r for r in ROSTER if r.rs485)
SLOW_ROLES: tuple[Role, ...] = tuple(r for r in ROSTER if r.cadence == "slow")
HEARTBEAT_ROLES: tuple[Role, ...] = tuple(r for r in ROSTER if r.heartbeat_configurable)
topics.name_sources({topic: r.series for r in ROSTER for topic in r.topics})


def role(key: str) -> Role:
    """The role of ``key`` (KeyError for none)."""
    for r in ROSTER:
        if r.key == key:
            return r
    raise KeyError(key)


def by_poll(name: str) -> Role | None:
    """The role whose read the poll plan calls ``name`` (None: another transaction)."""
    return next((r for r in ROSTER if r.poll == name), None)
