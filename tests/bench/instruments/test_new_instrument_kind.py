"""A new instrument kind is one roster entry: a thermocouple module added to the roster at test
time (the generic driver ``drivers.profile_instrument.ProfileInstrument``, the generic emulator
``sim.emulators.generic.ProfileEmulator``, a profile file) is, with no other code changed,
identified, polled in the slow rotation, recorded on its own topic (read back with the
independent ``mcap`` reader), supervised for freshness (a ``[[faults]]`` no_reply on it trips
the run naming it, the safe sequence confirmed), checked by ``bench doctor`` and sized into the
shared line's tick budget (``bench check`` refuses a read of it the tick cannot carry).

The profile: the MB8ART 8-channel module's input registers 0-3 as thermocouple channels, which
that module reports in tenths of a degree whatever its measuring-range register says (source:
github.com/packerlschupfer/ESP32-MB8ART HARDWARE.md, as ``configs/devices/mb8art.toml``), its
equipment type (holding register 64 = 57) as its identity.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from bench.backends.base import PollPlan
from bench.cli import main
from bench.config.sections import LimitsSection
from bench.instruments import ROSTER, Role
from bench.recording import read_recording, topics
from bench.recording.topics import DeclaredSchema
from bench.run import InstrumentPoller, RunRecord, Supervisor
from drivers.profile_instrument import ProfileInstrument
from tests.bench.run.fake_roles import FakeBackend
from wire.timing import read_registers_size

# Its first four channels: the shared line's busiest tick (sensor read, setpoint write, one slow
# read) has room for a read of four registers at 115200 baud and 100 Hz, not of eight.
CHANNELS = tuple(f"channel_{i}_c" for i in range(1, 5))
_CHANNEL = """
[values.{name}]
address = {address}
type = "int16"
function = 4
scale = 0.1
invalid = {{ "30000" = "open circuit", "-30000" = "sensor error" }}
unit = "°C"
description = "thermocouple channel {number}"
"""
HEADER = """# MB8ART 8-channel module, its channels as thermocouple inputs (always in tenths).
# Source: github.com/packerlschupfer/ESP32-MB8ART HARDWARE.md (input registers 0-7 the channels,
# int16 x0.1 degC, 30000 open circuit, -30000 sensor error; holding 64 equipment type 57).
[device]
name = "mb8art-thermocouple"
role = "temperature"
description = "MB8ART 8-channel module as a thermocouple input module"
source = "github.com/packerlschupfer/ESP32-MB8ART HARDWARE.md"
word_order = "high_first"

[identity]
type = "uint16"
address = 64
function = 3
expected = 57
"""


def profile_text(channels: tuple[str, ...] = CHANNELS) -> str:
    return HEADER + "".join(_CHANNEL.format(name=name, address=i, number=i + 1)
                            for i, name in enumerate(channels))


PROFILE = profile_text()


def thermocouple(profile: Path, channels: tuple[str, ...] = CHANNELS) -> Role:
    """The one roster entry of the new kind (reading ``channels``, those of its profile)."""
    schema = DeclaredSchema("/bench/thermocouple", channels)
    return Role(
        key="thermocouple", label="thermocouple module", driver=ProfileInstrument,
        profile_role="temperature", cadence="slow", poll="thermocouple read",
        freshness="answer", fresh="fresh thermocouple reading", schema=schema,
        record=lambda values, _setpoint_a: {name: values[name] for name in channels},
        fault_device="instrument:thermocouple",
        read_size=lambda driver: (read_registers_size(len(channels)),),
        read=lambda driver: driver.read(), views=(("temperature", channels[0]),),
        series="thermocouple", default_unit=9, default_profile=str(profile))


SCHEMA = thermocouple(Path()).schema


@pytest.fixture(scope="module")
def added(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """The roster with the thermocouple module added (and as it was afterwards)."""
    where = tmp_path_factory.mktemp("thermocouple")
    profile = where / "mb8art-thermocouple.toml"
    profile.write_text(PROFILE)
    before = ROSTER.extended(thermocouple(profile))
    try:
        yield where
    finally:
        ROSTER.restore(before)


BASE = ("--set", "protocol.duration_s=2.5", "--set", "protocol.step_time_s=1.0")


@pytest.fixture(scope="module")
def normal_run(added: Path) -> tuple[int, dict[str, Any], Path]:
    out = added / "run"
    code = main(["run", "step-load", "--json", *BASE, "--out", str(out)])
    return code, json.loads((out / "summary.json").read_text()), out


def _mcap_topic(path: Path, topic: str) -> dict[str, list[float]]:
    """One topic's fields, read with the independent ``mcap`` reader."""
    columns: dict[str, list[float]] = {}
    with path.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, _, _, proto in reader.iter_decoded_messages(topics=[topic]):
            for field in proto.DESCRIPTOR.fields:
                columns.setdefault(field.name, []).append(getattr(proto, field.name))
    return columns


def test_it_is_polled_recorded_on_its_own_topic_and_counted_on_the_line(
        normal_run: tuple[int, dict[str, Any], Path]) -> None:
    code, summary, out = normal_run
    assert code == 0, summary["reason"]
    assert summary["status"] == "success"
    # its driver on the shared line, counted with the others (unit 9, no failure)
    bus = summary["bus"]["thermocouple"]
    assert bus["transactions"] > 50 and bus["failures"] == 0, bus
    got = _mcap_topic(out / "run.mcap", SCHEMA.topic)
    assert set(CHANNELS) <= set(got), got.keys()
    # 2.5 s at 100 Hz, one slow turn in three (load controller, brake monitor, thermocouple)
    assert 70 <= len(got[CHANNELS[0]]) <= 90, len(got[CHANNELS[0]])
    assert all(v == 0.0 for name in CHANNELS for v in got[name])  # the generic emulator's 0
    # its topic declared to the recording layer by the roster: its schema, its Rerun legend
    assert topics.SCHEMAS[SCHEMA.topic].fields == CHANNELS
    assert topics.series_name(SCHEMA.topic, CHANNELS[0]) == "thermocouple: channel_1_c"
    # the bench's own topics unchanged by it
    recording = read_recording(out / "run.mcap")
    assert set(recording["/bench/brake"]) >= {"coil_current_a", "status"}


def test_a_dead_one_trips_the_watchdog_naming_it_with_the_safe_sequence_confirmed(
        added: Path) -> None:
    out = added / "dead"
    fault = '{device="instrument",instrument="thermocouple",kind="no_reply",start_s=1.2}'
    code = main(["run", "step-load", "--json", *BASE, "--set", f"faults=[{fault}]",
                 "--out", str(out)])
    summary = json.loads((out / "summary.json").read_text())
    assert code == 4, summary["reason"]
    assert summary["trip"]["cause"] == "watchdog"
    assert "no fresh thermocouple reading" in summary["trip"]["message"], summary["trip"]
    # watchdog_ticks (5): it has no limits key of its own
    assert "(limit 5)" in summary["trip"]["message"], summary["trip"]
    assert 120 < summary["ticks"] < 130, summary["ticks"]
    assert [s["name"] for s in summary["safe_sequence"]] == ["release load", "disable drive"]
    assert all(s["confirmed"] for s in summary["safe_sequence"]), summary["safe_sequence"]
    recording = read_recording(out / "run.mcap")
    assert recording.status == "abort" and "thermocouple" in recording.reason


def test_doctor_identifies_and_times_it(added: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    main(["doctor", "--json"])
    checks = {c["name"]: c for c in json.loads(capsys.readouterr().out)["checks"]}
    assert checks["thermocouple identity"]["status"] == "PASS", checks["thermocouple identity"]
    assert "thermocouple latency" in checks, sorted(checks)


@contextlib.contextmanager
def swapped(role: Role) -> Iterator[None]:
    """The roster with ``role`` in place of the thermocouple module added."""
    now = ROSTER.roles
    ROSTER.restore((*(r for r in now if r.key != role.key), role))
    try:
        yield
    finally:
        ROSTER.restore(now)


def test_the_line_budget_sizes_the_shared_line_with_it(
        added: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """All eight channels in one read do not fit the shared line's tick beside the sensor read
    and the setpoint write: ``bench check`` refuses the bench (exit 3), naming its read."""
    eight = tuple(f"channel_{i}_c" for i in range(1, 9))
    profile = added / "mb8art-thermocouple-8.toml"
    profile.write_text(profile_text(eight))
    with swapped(thermocouple(profile, eight)):
        code = main(["check", "configs/bench/sim.toml"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 3 and len(err) == 1, err
    assert "bench.tick_hz" in err[0] and "thermocouple read 3.44 ms" in err[0], err


class FakeThermocouple:
    """The new kind's driver, faked: it answers ``values`` (or fails like the others)."""

    def __init__(self) -> None:
        self.values = dict.fromkeys(CHANNELS, 25.0)

    def read(self) -> dict[str, float]:
        return dict(self.values)


def _hottest(values: Mapping[str, Any], _limits: LimitsSection) -> tuple[str, str] | None:
    name, hottest = max(values.items(), key=lambda item: item[1])
    if hottest > 100.0:
        return "over_temperature", f"thermocouple module: {name} {hottest:g} °C above 100 °C"
    return None


def test_what_it_supplies_reaches_its_own_check_through_the_poller(added: Path) -> None:
    """Its supply (by key: no field of Readings) and its own check in the supervisor, with no
    other code: the poller's slow read of it, the readings, the supervisor's trip."""
    role = dataclasses.replace(thermocouple(added / "mb8art-thermocouple.toml"),
                               supply=dict, check=_hottest)
    with swapped(role):
        backend = FakeBackend()
        backend.thermocouple = FakeThermocouple()  # type: ignore[attr-defined]
        t = [0.0]
        poller = InstrumentPoller(backend, RunRecord(None),  # type: ignore[arg-type]
                                  PollPlan.standard(), 0.01, setpoint_a=lambda: 0.0,
                                  bench_time_s=lambda: t[0])
        supervisor = Supervisor(LimitsSection())
        assert poller.read_role(role, 0.0) is not None
        readings = poller.readings(None, True)
        assert readings.fresh == {"thermocouple": True}
        assert readings.supplied["thermocouple"][CHANNELS[0]] == 25.0
        assert supervisor.check(dataclasses.replace(readings, sensor_fresh=True)) is None
        backend.thermocouple.values[CHANNELS[2]] = 130.0  # type: ignore[attr-defined]
        t[0] = 0.01
        poller.read_role(role, 0.01)
        trip = supervisor.check(dataclasses.replace(poller.readings(None, True),
                                                    sensor_fresh=True))
        assert trip is not None and trip.cause == "over_temperature"
        assert trip.message == "thermocouple module: channel_3_c 130 °C above 100 °C"


def test_a_role_taken_off_the_roster_takes_its_topic_along(added: Path) -> None:
    assert SCHEMA.topic in topics.SCHEMAS
    with swapped(thermocouple(added / "mb8art-thermocouple.toml", CHANNELS[:2])):
        assert topics.SCHEMAS[SCHEMA.topic].fields == CHANNELS[:2]
    assert topics.SCHEMAS[SCHEMA.topic].fields == CHANNELS
    before = ROSTER.roles
    ROSTER.restore(tuple(r for r in before if r.key != "thermocouple"))
    try:
        assert SCHEMA.topic not in topics.SCHEMAS and SCHEMA.topic not in topics.SOURCES
        assert "/bench/brake" in topics.SCHEMAS  # the shipped roles' stay
    finally:
        ROSTER.restore(before)
