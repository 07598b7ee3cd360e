"""Topic names and their declared schemas: what every producer writes and every reader relies on.

One :class:`DeclaredSchema` per topic (documented in ``docs/recording.md``): the runner writes
bench topics through them (``bench.run.RunRecord``), the analysis and the replay name their fields
through them (``bench.instruments.SENSOR_SCHEMA.field("torque_nm")``), so a renamed field fails at
import, not in a recording. The instruments' topics (``/bench/sensor``, ``/bench/load_controller``,
``/bench/brake``, ``/bench/motor``, ``/bench/drive_power``) are declared by their roles in the
roster (``bench.instruments``), which hands them down here (:func:`register`) when it is built;
``/bench/loop`` also carries the bus counters per instrument (``extra``: names built from the
instruments of the bench); ``/sim/*`` come from the simulated world's blocks.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

BENCH_TIMELINE = "bench_time"  # Rerun: bench time as a duration since the run start
LOG_TIMELINE = "log_time"  # Rerun: the MCAP log time (Unix timestamp)

SENSOR_SAMPLES = "/bench/sensor_samples"
CONTROL = "/bench/control"
LOOP = "/bench/loop"
WINDOWS = "/bench/windows"
EVENTS = "/bench/events"
INSTRUMENTS = "/bench/instruments"  # /bench/instruments/<name>: the [[instruments]]
SIM_MOTOR = "/sim/motor"
SIM_BRAKE = "/sim/brake"
SIM_REALTIME = "/sim/realtime"
SIM_ENERGY = "/sim/energy"


@dataclass(frozen=True)
class DeclaredSchema:
    """A topic and its fields in the order they are written (``t_s`` apart).

    ``extra``: further fields are allowed after the declared ones (``/bench/loop``'s counters
    per instrument); otherwise a write must give exactly the declared fields.
    """

    topic: str
    fields: tuple[str, ...]
    extra: bool = False

    def field(self, name: str) -> str:
        """``name``, checked to be one of the topic's declared fields (KeyError if not)."""
        if name not in self.fields:
            raise KeyError(f"{self.topic} has no field {name!r} (fields: {', '.join(self.fields)})")
        return name

    def check(self, names: Iterable[str]) -> None:
        """Raise ValueError unless ``names`` (the keys of one write) fit the schema."""
        given = tuple(names)
        declared = given[: len(self.fields)] if self.extra else given
        if declared != self.fields:
            raise ValueError(f"{self.topic}: written fields {given} do not match the declared "
                             f"{self.fields}")


# One message per internal sample of the sensor, read from its sample buffer ([rs485.samples]).
SENSOR_SAMPLES_SCHEMA = DeclaredSchema(SENSOR_SAMPLES, ("torque_nm", "speed_rad_s", "sample_index"))
CONTROL_SCHEMA = DeclaredSchema(CONTROL, (
    "load_reference_nm", "speed_reference_rad_s", "current_command_a", "error_nm",
    "feed_forward_a", "integral_a", "limited",
))
# One message per measurement window a protocol declares (efficiency-map: one per grid point).
WINDOWS_SCHEMA = DeclaredSchema(WINDOWS, (
    "index", "speed_reference_rad_s", "load_reference_nm", "t_start_s", "t_end_s", "settled",
))
LOOP_SCHEMA = DeclaredSchema(LOOP, ("tick", "lateness_s", "duration_s", "sensor_fresh"), extra=True)
SIM_MOTOR_SCHEMA = DeclaredSchema(SIM_MOTOR, (
    "theta_rad", "omega_rad_s", "i_d_a", "i_q_a", "u_d_v", "u_q_v", "te_nm", "tm_nm",
    "p_dc_w", "p_terminal_w", "p_shaft_w", "p_copper_w", "p_iron_w", "p_friction_w",
    "p_inverter_w",
))
SIM_BRAKE_SCHEMA = DeclaredSchema(SIM_BRAKE, (
    "current_a", "torque_nm", "coil_temperature_c", "water_out_c",
))

SIM_REALTIME_SCHEMA = DeclaredSchema(SIM_REALTIME, ("overruns", "skipped_s", "max_lag_s"))
# Once a tick: the world's energy drawn at the DC bus and given at the shaft since the start.
SIM_ENERGY_SCHEMA = DeclaredSchema(SIM_ENERGY, ("e_dc_j", "e_shaft_j"))

# Every declared topic: these, and the instruments' once the roster has registered them.
SCHEMAS = {s.topic: s for s in (SENSOR_SAMPLES_SCHEMA, CONTROL_SCHEMA, WINDOWS_SCHEMA,
                                LOOP_SCHEMA, SIM_MOTOR_SCHEMA, SIM_BRAKE_SCHEMA,
                                SIM_REALTIME_SCHEMA, SIM_ENERGY_SCHEMA)}

# The documented minimum of the topics the analysis relies on (kept for readers of old code).
SIM_MOTOR_FIELDS = SIM_MOTOR_SCHEMA.fields
SIM_BRAKE_FIELDS = SIM_BRAKE_SCHEMA.fields


def entity_path(topic: str, field: str) -> str:
    """The Rerun entity of one recorded field: ``<topic>/<field>``."""
    return f"{topic.rstrip('/')}/{field}"


# Where each topic's data comes from: the first word of every Rerun series name, so that one
# field from two sources (the sensor's and the drive's speed_rad_s) is two legend entries. The
# instruments' topics are named by the roster (``bench.instruments``: each role's ``series``),
# which passes them down through :func:`register` when it is built.
SOURCES = {
    SENSOR_SAMPLES: "sensor samples",
    SIM_MOTOR: "ground truth",
    SIM_BRAKE: "ground truth",
    SIM_ENERGY: "ground truth",
    CONTROL: "reference",
    LOOP: "loop",
    WINDOWS: "protocol",
    "/replay/series/input": "input",
    "/replay/series/without": "without (road only)",
    "/replay/series/with": "with (road + motor)",
}


def register(source: str, *schemas: DeclaredSchema) -> list[str]:
    """Declare the topics of one source (a roster's instrument: its ``series``): their schemas
    in :data:`SCHEMAS`, their source in :data:`SOURCES`; a topic keeps its first ones. Returns
    the topics newly declared (for :func:`forget`)."""
    added = []
    for schema in schemas:
        if schema.topic not in SCHEMAS:
            added.append(schema.topic)
        SCHEMAS.setdefault(schema.topic, schema)
        SOURCES.setdefault(schema.topic.rstrip("/"), source)
    return added


def forget(*names: str) -> None:
    """Undeclare topics :func:`register` declared (a role taken off the roster)."""
    for name in names:
        SCHEMAS.pop(name, None)
        SOURCES.pop(name.rstrip("/"), None)


def series_name(topic: str, field: str) -> str:
    """The Rerun series (legend) name of one recorded field: ``<source>: <field>``."""
    source = SOURCES.get(topic.rstrip("/"), topic.rstrip("/").rsplit("/", 1)[-1])
    return f"{source}: {field}"
