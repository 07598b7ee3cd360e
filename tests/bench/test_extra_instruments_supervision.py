"""``bench.extra_instruments`` on its own, over a real pty to the line emulator serving the
shipped SINAMICS V20 and MB8ART profiles (the generic emulator): a bit that trips, a warning
limit (one event), a limited channel that reports a sentinel (one event, no trip), the counter
freshness rule; and ``bench check``'s busiest tick with the instruments' turn."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest

from bench.cli import main
from bench.config import DEFAULT_BENCH_CONFIG, load_config
from bench.config.instruments import InstrumentSpec
from bench.extra_instruments import ExtraInstruments
from drivers import ModbusRtuClient
from sim.emulators import Rs485LineEmulator, line_instruments
from sim.emulators.generic import Binding, ProfileEmulator
from sim.world import World, WorldParameters
from wire.profiles import load_profile

pytestmark = pytest.mark.timeout(60)
ROOT = Path(__file__).resolve().parents[2]
DEVICES = ROOT / "configs" / "devices"


@pytest.fixture(scope="module")
def client() -> Iterator[ModbusRtuClient]:
    world = World(WorldParameters.from_config(load_config(DEFAULT_BENCH_CONFIG).config), seed=0)
    instruments = line_instruments(world.params)
    instruments[24] = ProfileEmulator(load_profile(DEVICES / "sinamics-v20.toml"), {
        "status_word": Binding(constant=60215), "actual_speed_pct": Binding(constant=42.0)})
    instruments[21] = ProfileEmulator(load_profile(DEVICES / "mb8art.toml"), {
        "channel_1_c": Binding(constant=85.0), "channel_2_c": Binding(raw=30000)})
    with Rs485LineEmulator(world, instruments) as line, \
            ModbusRtuClient(line.path, timeout_s=0.2) as master:
        yield master


def _extras(client: ModbusRtuClient, **spec: object) -> tuple[ExtraInstruments, list[str]]:
    extras = ExtraInstruments((InstrumentSpec.model_validate(spec),), client, "test")
    return extras, []


def _read_fully(extras: ExtraInstruments, t: float, events: list[str]) -> None:
    for _ in range(sum(len(s.reader.blocks) for s in extras.states)):
        extras.poll(t, None, lambda _t, _level, message: events.append(message))


def test_a_bit_that_trips_names_the_instrument_and_bit(client: ModbusRtuClient) -> None:
    extras, events = _extras(client, name="drive", profile="sinamics-v20", unit=24,
                             limits={"status_word.running": {"trip_if": True},
                                     "status_word.fault": {"trip_if": True}})
    _read_fully(extras, 0.1, events)
    trip = extras.check(0.1, lambda *_: None)
    assert trip is not None and trip.cause == "instrument_limit"
    assert trip.message == "instrument drive: status_word.running is set (trip_if)"


def test_a_warning_once_and_a_sentinel_named_not_tripped(client: ModbusRtuClient) -> None:
    extras, events = _extras(client, name="temps", profile="mb8art", unit=21,
                             values=("channel_1_c", "channel_2_c"),
                             limits={"channel_1_c": {"warn_above": 80.0, "trip_above": 90.0},
                                     "channel_2_c": {"trip_above": 90.0}})
    log = lambda _t, _level, message: events.append(message)  # noqa: E731
    for t in (0.1, 0.2):
        _read_fully(extras, t, events)
        assert extras.check(t, log) is None
    assert events == ["instrument temps: channel_1_c = 85 °C above warn_above 80",
                      "instrument temps: channel_2_c: open circuit (its limits cannot be "
                      "checked)"]


def test_the_counter_rule_stales_a_counter_that_does_not_move(client: ModbusRtuClient) -> None:
    extras, events = _extras(client, name="drive", profile="sinamics-v20", unit=24,
                             freshness="counter", counter="actual_speed_pct",
                             stale_after_s=0.5, poll_period_s=0.1)
    for t in (0.1, 0.3, 0.5, 0.7):  # the first reading is fresh; a constant counter never again
        _read_fully(extras, t, events)
    trip = extras.check(0.7, lambda *_: None)
    assert trip is not None and trip.cause == "instrument_stale"
    assert trip.message.startswith("instrument drive: no fresh reading for 0.60 s (freshness "
                                   "'counter'")


def test_bench_check_prints_the_busiest_tick_with_the_instruments_turn(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = f'include = ["{ROOT / "configs" / "bench" / "sim.toml"}"]\n'
    entry = '[[instruments]]\nname = "supply"\nprofile = "eastron-sdm120"\nunit = 22\n'
    fits = tmp_path / "fits.toml"
    fits.write_text(base + entry + "max_registers_per_read = 6\n")
    assert main(["check", str(fits), "--json"]) == 0
    findings = json.loads(capsys.readouterr().out)[str(fits)]["findings"]
    (busiest,) = [f for f in findings if f["quantity"] == "line rs485 (busiest tick)"]
    # its largest block (6 registers) is no longer than the brake monitor's read, the largest
    # slow turn: the busiest tick is unchanged
    assert busiest["value"] <= 9.0 and "brake-monitor read 3.06 ms" in busiest["note"]
    too_big = tmp_path / "too_big.toml"
    too_big.write_text(base + entry)  # 38 registers a request: 9.17 ms
    assert main(["check", str(too_big)]) == 3
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "bench.tick_hz" in line and "extra-instrument block read 9.17 ms" in line
