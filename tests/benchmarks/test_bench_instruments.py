"""Extra-instrument benchmarks (``make bench``), over a real pty to the line emulator with wire
timing at 115200 baud, an MB8ART and an SDM120 (the shipped profiles, served by the generic
emulator, noise seeded 0 and 1) on the line beside the three bench instruments.

1. The tick still fits its budget: ``bench check``'s busiest tick with the two instruments (their
   turn in the slow rotation, 6 registers a request) within 90 % of a 10 ms tick, and each of
   their block reads measured no longer than the brake monitor's read (the slow turn it shares,
   measured in the same run) plus 15 %.
2. The sensor read stays at 90 % or more of its wire limit with them on the line.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from bench.backends.line_budget import line_budgets
from bench.config import load_config
from bench.config.schema import Config
from bench.extra_instruments import ExtraInstruments
from drivers import BrakeMonitor, ModbusRtuClient, TorqueSensor
from sim.emulators import Rs485LineEmulator, line_instruments
from sim.emulators.generic import Binding, ProfileEmulator
from sim.world import World, WorldParameters
from wire.profiles import load_profile
from wire.timing import SerialTiming

REPO = Path(__file__).resolve().parents[2]
BAUD = 115200
TIMING = SerialTiming(BAUD)
ROUNDS, BATCH = 40, 20
PEER_MARGIN = 1.15
INSTRUMENTS = '''
[[instruments]]
name = "temps"
profile = "mb8art"
unit = 21
max_registers_per_read = 6
[[instruments]]
name = "supply"
profile = "eastron-sdm120"
unit = 22
max_registers_per_read = 6
'''


@pytest.fixture(scope="module")
def config(tmp_path_factory: pytest.TempPathFactory) -> Config:
    path = tmp_path_factory.mktemp("bench") / "bench.toml"
    path.write_text(f'include = ["{REPO / "configs/bench/sim.toml"}"]\n{INSTRUMENTS}')
    return load_config(path).config


@pytest.fixture(scope="module")
def line(config: Config) -> Iterator[Rs485LineEmulator]:
    world = World(WorldParameters.from_config(config), seed=0)
    world.set_drive(True, 100.0)
    world.advance(world.steps_for(0.2))
    instruments = line_instruments(world.params)
    instruments[21] = ProfileEmulator(load_profile(REPO / "configs/devices/mb8art.toml"), {
        "channel_1_c": Binding(signal="brake_temperature_c", noise=0.05)}, seed=0)
    instruments[22] = ProfileEmulator(load_profile(REPO / "configs/devices/eastron-sdm120.toml"),
                                      {"voltage_v": Binding(signal="dc_bus_v", noise=0.1)},
                                      seed=1)
    with Rs485LineEmulator(world, instruments, timing=TIMING) as emulator:
        yield emulator


def _median_s(call: Any, n: int = 30) -> float:
    times = []
    for _ in range(n):
        started = time.perf_counter()
        call()
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def test_the_tick_fits_its_budget_with_two_extra_instruments(benchmark: Any, config: Config,
                                                             line: Rs485LineEmulator) -> None:
    (shared, *_) = line_budgets(config, None)
    assert shared.fits, shared.describe()
    with ModbusRtuClient(line.path, baudrate=BAUD) as client:
        extras = ExtraInstruments(config.instruments, client, "bench.toml")
        brake = BrakeMonitor(client, 3)
        peer_s = _median_s(brake.read)
        blocks = [(state, i) for state in extras.states for i in range(len(state.reader.blocks))]

        def every_block() -> None:
            for state, i in blocks:
                state.reader.read_blocks([i])

        benchmark.pedantic(every_block, rounds=10, iterations=1, warmup_rounds=1)
        worst_s = max(_median_s(lambda s=state, i=i: s.reader.read_blocks([i]), 10)
                      for state, i in blocks)
        assert all(client.stats(u).failures == 0 for u in (3, 21, 22))
    benchmark.extra_info.update({
        "busiest_tick_ms": round(shared.used_s * 1e3, 3),
        "share_ms": round(shared.share_s * 1e3, 3),
        "blocks": len(blocks), "worst_block_ms": round(worst_s * 1e3, 3),
        "brake_monitor_read_ms": round(peer_s * 1e3, 3)})
    print(f"\n{benchmark.name}: {benchmark.extra_info}")
    assert worst_s <= PEER_MARGIN * peer_s


def test_the_sensor_read_stays_near_its_wire_limit(benchmark: Any, config: Config,
                                                   line: Rs485LineEmulator) -> None:
    """Judged against a peer measured in the same run, batch by batch in turn: the same read on
    a line without the two instruments. The absolute figure (required: 90 % of the wire limit,
    as ``test_bench_modbus.py`` requires of the bare line) is asserted too."""
    world = World(WorldParameters.from_config(config), seed=0)
    world.set_drive(True, 100.0)
    world.advance(world.steps_for(0.2))
    with Rs485LineEmulator(world, line_instruments(world.params), timing=TIMING) as bare, \
            ModbusRtuClient(line.path, baudrate=BAUD) as with_client, \
            ModbusRtuClient(bare.path, baudrate=BAUD) as bare_client:
        sensors = {"with": TorqueSensor(with_client), "bare": TorqueSensor(bare_client)}
        plan = sensors["with"].read_plan()
        batches: dict[str, list[float]] = {"with": [], "bare": []}

        def both() -> None:
            for key, sensor in sensors.items():
                started = time.perf_counter()
                for _ in range(BATCH):
                    sensor.read()
                batches[key].append((time.perf_counter() - started) / BATCH)

        benchmark.pedantic(both, rounds=ROUNDS, iterations=1, warmup_rounds=1)
        assert with_client.stats(1).failures == 0 and bare_client.stats(1).failures == 0
    limit_hz = TIMING.max_rate_hz(plan)
    fraction = {k: 1.0 / statistics.median(v) / limit_hz for k, v in batches.items()}
    benchmark.extra_info.update({f"fraction_of_wire_limit_{k}": round(v, 3)
                                 for k, v in fraction.items()})
    print(f"\n{benchmark.name}: {benchmark.extra_info}")
    assert fraction["with"] >= 0.95 * fraction["bare"]
    assert 0.90 <= fraction["with"] <= 1.0
