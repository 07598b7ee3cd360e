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

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, overload

from bench.config.sections import LimitsSection
from bench.recording import topics
from bench.recording.topics import DeclaredSchema
from drivers.brake_monitor import BrakeMonitor
from drivers.load_controller import LoadController
from drivers.motor_drive import MotorDrive
from drivers.torque_sensor import RPM_TO_RAD_S, TorqueSensor
from wire.registers import AlarmCause, LoadStatus
from wire.timing import TransactionSize

Freshness = Literal["counter", "heartbeat", "reply_age", "answer"]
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
    schema: DeclaredSchema  # the topic its readings are recorded on (name and fields)
    # a reading -> the fields of its ``schema`` (``setpoint_a``: the load controller's current
    # setpoint now, for a topic that records it)
    record: Callable[[Any, float], dict[str, float]]
    fault_device: str  # the ``[[faults]]`` device its emulator answers to
    # the supervisor's Readings field saying it was fresh this tick ("": none, its flag is in
    # ``Readings.fresh`` by key), and the Readings fields it fills (none: what it supplies is
    # in ``Readings.supplied`` by key)
    fresh_field: str = ""
    supplies: tuple[str, ...] = ()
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
    # a role whose supplies are no Readings fields: the supervisor's check of them every tick
    # (its newest fresh reading's, by key: Readings.supplied) -> (cause, message) of a trip
    check: Callable[[Mapping[str, Any], LimitsSection], tuple[str, str] | None] | None = None
    also_records: tuple[DeclaredSchema, ...] = ()  # further topics of its readings
    # a role without config keys of its own ([rs485.<key>], rs485.units.<key>): its unit id
    # and profile (a name in configs/devices/ or a path)
    default_unit: int | None = None
    default_profile: str | None = None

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


# The instruments' topics (docs/recording.md): each role's ``schema``, handed down to
# ``bench.recording.topics`` (``register``) when the roster is built.
SENSOR_SCHEMA = DeclaredSchema("/bench/sensor", (
    "torque_nm", "speed_rad_s", "speed_rpm", "power_w", "sample_count", "status",
))
LOAD_CONTROLLER_SCHEMA = DeclaredSchema("/bench/load_controller", (
    "brake_current_a", "measured_torque_nm", "current_setpoint_a", "status", "alarm_cause",
))
BRAKE_SCHEMA = DeclaredSchema("/bench/brake", (
    "coil_current_a", "coil_temperature_c", "water_inlet_c", "water_outlet_c",
    "water_flow_l_min", "status",
))
MOTOR_SCHEMA = DeclaredSchema("/bench/motor", (
    "speed_rad_s", "torque_nm", "i_d_a", "i_q_a", "dc_bus_v", "motor_temperature_c",
    "fault_code", "state",
))
# One message per DRIVE_POWER frame: the DC bus, each the mean over the frame's 10 ms period.
DRIVE_POWER_SCHEMA = DeclaredSchema("/bench/drive_power", (
    "dc_bus_v", "dc_bus_current_a", "power_w", "counter",
))


def _sensor_fields(sample: Any, _setpoint_a: float) -> dict[str, float]:
    return {"torque_nm": sample.torque_nm, "speed_rad_s": sample.speed_rpm * RPM_TO_RAD_S,
            "speed_rpm": sample.speed_rpm, "power_w": sample.power_w,
            "sample_count": float(sample.sample_count), "status": float(int(sample.status))}


def _load_controller_fields(status: Any, setpoint_a: float) -> dict[str, float]:
    return {"brake_current_a": status.brake_current_a,
            "measured_torque_nm": status.measured_torque_nm,
            "current_setpoint_a": setpoint_a,
            "status": float(int(status.status)),
            "alarm_cause": float(int(status.alarm_cause))}


def _brake_fields(brake: Any, _setpoint_a: float) -> dict[str, float]:
    return {"coil_current_a": brake.coil_current_a,
            "coil_temperature_c": brake.coil_temperature_c,
            "water_inlet_c": brake.water_inlet_c,
            "water_outlet_c": brake.water_outlet_c,
            "water_flow_l_min": brake.water_flow_l_min,
            "status": float(int(brake.status))}


def _motor_fields(frames: Any, _setpoint_a: float) -> dict[str, float]:
    """The drive's (status, health or None) frames."""
    status, health = frames
    return {"speed_rad_s": status.speed_rad_s,
            "torque_nm": status.torque_nm,
            "i_d_a": status.i_d_a,
            "i_q_a": status.i_q_a,
            "dc_bus_v": health.dc_bus_v if health else math.nan,
            "motor_temperature_c": health.motor_temperature_c if health else math.nan,
            "fault_code": float(health.fault) if health else math.nan,
            "state": float(int(health.state)) if health else math.nan}


SENSOR = Role(
    key="sensor", label="torque sensor", driver=TorqueSensor, profile_role="torque_sensor",
    cadence="every_tick", poll="sensor read", freshness="counter",
    fresh="fresh sensor sample", fresh_field="sensor_fresh", schema=SENSOR_SCHEMA,
    record=_sensor_fields,
    supplies=("torque_nm", "speed_rad_s", "power_w", "sensor_overrange"),
    fault_device="sensor", read_size=lambda driver: driver.read_plan(),
    read=lambda driver: driver.read(), views=(("speed", "speed_rad_s"), ("torque", "torque_nm")),
    series="sensor")
LOAD_CONTROLLER = Role(
    key="load_controller", label="load controller", driver=LoadController,
    profile_role="load_controller", cadence="slow", poll="load-controller status read",
    freshness="heartbeat", fresh="fresh load controller status",
    fresh_field="load_controller_fresh", schema=LOAD_CONTROLLER_SCHEMA,
    record=_load_controller_fields,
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
    fresh_field="brake_monitor_fresh", schema=BRAKE_SCHEMA, record=_brake_fields,
    supplies=("coil_current_a", "brake_temperature_c", "water_flow_l_min"),
    fault_device="brake_monitor", heartbeat_configurable=True, emulated_layout_only=True,
    read_size=lambda driver: (driver.READ_SIZE,), read=lambda driver: driver.read(),
    views=(("brake current", "coil_current_a"), ("temperature", "coil_temperature_c"),
           ("temperature", "water_inlet_c"), ("temperature", "water_outlet_c")),
    series="brake monitor", supply=_brake_monitor_supplies, plausible=("coil_current_a",))
DRIVE = Role(
    key="drive", label="motor drive", driver=MotorDrive, profile_role=None, cadence="stream",
    poll="drive frames", freshness="reply_age", fresh="drive status on CAN",
    fresh_field="drive_fresh", schema=MOTOR_SCHEMA, record=_motor_fields,
    supplies=("drive_speed_rad_s", "drive_health_age_s", "drive_heartbeat_age_s",
              "drive_fault_code", "motor_temperature_c"),
    fault_device="drive", views=(("speed", "speed_rad_s"), ("torque", "torque_nm")),
    series="drive", also_records=(DRIVE_POWER_SCHEMA,))


class Roster(Sequence[Role]):
    """The bench's roles, in order, with the subsets the rest of ``bench`` iterates (computed
    once per set of roles). One instance, :data:`ROSTER`: everything reads it when it runs,
    so :meth:`extended` (a test's new instrument kind) is seen everywhere."""

    def __init__(self, roles: Sequence[Role]) -> None:
        self._declared: dict[Role, list[str]] = {}  # the topics each role declared
        self._set(tuple(roles))

    def _set(self, roles: tuple[Role, ...]) -> None:
        self.roles = roles
        self.rs485: tuple[Role, ...] = tuple(r for r in roles if r.rs485)
        self.slow: tuple[Role, ...] = tuple(r for r in roles if r.cadence == "slow")
        self.heartbeat: tuple[Role, ...] = tuple(r for r in roles if r.heartbeat_configurable)
        for gone in [r for r in self._declared if r not in roles]:
            topics.forget(*self._declared.pop(gone))
        for r in roles:  # their topics, for the recording layer (schemas, Rerun series names)
            if r not in self._declared:
                self._declared[r] = topics.register(r.series or r.key, r.schema,
                                                    *r.also_records)

    def extended(self, *roles: Role) -> tuple[Role, ...]:
        """Add ``roles`` (after the others); returns the roles before, for :meth:`restore`."""
        before = self.roles
        self._set((*before, *roles))
        return before

    def restore(self, roles: tuple[Role, ...]) -> None:
        self._set(roles)

    def __iter__(self) -> Iterator[Role]:
        return iter(self.roles)

    def __len__(self) -> int:
        return len(self.roles)

    @overload
    def __getitem__(self, index: int) -> Role: ...
    @overload
    def __getitem__(self, index: slice) -> Sequence[Role]: ...
    def __getitem__(self, index: int | slice) -> Role | Sequence[Role]:
        return self.roles[index]

    def role(self, key: str) -> Role:
        """The role of ``key`` (KeyError for none)."""
        for r in self.roles:
            if r.key == key:
                return r
        raise KeyError(key)

    def by_poll(self, name: str) -> Role | None:
        """The role whose read the poll plan calls ``name`` (None: another transaction)."""
        return next((r for r in self.roles if r.poll == name), None)


class _Subset(Sequence[Role]):
    """One of the roster's subsets, as it is now (``RS485_ROLES`` ...)."""

    def __init__(self, which: str) -> None:
        self._which = which

    def _roles(self) -> tuple[Role, ...]:
        roles: tuple[Role, ...] = getattr(ROSTER, self._which)
        return roles

    def __iter__(self) -> Iterator[Role]:
        return iter(self._roles())

    def __len__(self) -> int:
        return len(self._roles())

    @overload
    def __getitem__(self, index: int) -> Role: ...
    @overload
    def __getitem__(self, index: slice) -> Sequence[Role]: ...
    def __getitem__(self, index: int | slice) -> Role | Sequence[Role]:
        return self._roles()[index]


ROSTER = Roster((SENSOR, LOAD_CONTROLLER, BRAKE_MONITOR, DRIVE))
RS485_ROLES: Sequence[Role] = _Subset("rs485")
SLOW_ROLES: Sequence[Role] = _Subset("slow")
HEARTBEAT_ROLES: Sequence[Role] = _Subset("heartbeat")


def role(key: str) -> Role:
    """The role of ``key`` (KeyError for none)."""
    return ROSTER.role(key)


def by_poll(name: str) -> Role | None:
    """The role whose read the poll plan calls ``name`` (None: another transaction)."""
    return ROSTER.by_poll(name)
