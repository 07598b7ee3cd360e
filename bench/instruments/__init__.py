"""The bench's instruments as one roster of roles (``_roster``): see :class:`Role`."""

from bench.instruments._roster import (
    BRAKE_MONITOR,
    BRAKE_SCHEMA,
    DRIVE,
    DRIVE_POWER_SCHEMA,
    HEARTBEAT_ROLES,
    LOAD_CONTROLLER,
    LOAD_CONTROLLER_SCHEMA,
    MOTOR_SCHEMA,
    ROSTER,
    RS485_ROLES,
    SENSOR,
    SENSOR_SCHEMA,
    SLOW_ROLES,
    Role,
    Roster,
    by_poll,
    role,
)

__all__ = ["BRAKE_MONITOR", "BRAKE_SCHEMA", "DRIVE", "DRIVE_POWER_SCHEMA", "HEARTBEAT_ROLES",
           "LOAD_CONTROLLER", "LOAD_CONTROLLER_SCHEMA", "MOTOR_SCHEMA", "ROSTER", "RS485_ROLES",
           "SENSOR", "SENSOR_SCHEMA", "SLOW_ROLES", "Role", "Roster", "by_poll", "role"]
