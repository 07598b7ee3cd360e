"""The served world's thread (``RealTimeWorld``) steps at least once a period whatever happened
before: a burst of requests (each catching the world up, the first waking it out of its
batches) must not leave it sleeping afterwards. A cycle that counted a period at every wake-up
once ran ahead of the wall clock: with the master silent, the world stopped for seconds and a
frozen host's load controller never timed out."""

from __future__ import annotations

import time

from bench.backends.served import private_group
from bench.config import DEFAULT_BENCH_CONFIG, load_config
from bench.session.serve import open_served_bench
from drivers import ModbusRtuClient


def test_a_burst_of_requests_then_silence_keeps_the_world_on_the_wall_clock() -> None:
    served = open_served_bench(load_config([DEFAULT_BENCH_CONFIG], (), ("bench",)), "sim.toml",
                               can_channel=private_group())
    try:
        served.bench.start()
        world = served.realtime.start()
        assert world.period_s == 0.01  # the drive's shortest frame period
        line = served.bench.line
        assert line is not None
        client = ModbusRtuClient(line.path, timeout_s=0.2, retries=0)
        try:
            burst_end = time.perf_counter() + 0.5
            while time.perf_counter() < burst_end:  # requests back to back
                client.read_holding_registers(1, 0, 2)
        finally:
            client.close()
        start_wall, start_world = time.perf_counter(), served.bench.world.time_s
        time.sleep(1.5)  # silence: the steps go on, in 50 ms batches after 1 s
        advanced = served.bench.world.time_s - start_world
        elapsed = time.perf_counter() - start_wall
        assert advanced >= elapsed - 0.2, (advanced, elapsed)  # a batch and a stall at most
        assert world.overruns == 0, world.skipped_s
    finally:
        served.close()
