"""The served world's thread (``RealTimeWorld``) steps at least once a period whatever woke it:
a burst of CAN frames that wakes it many times must not leave it sleeping afterwards (a cycle
counted a period a wake-up once ran ahead of the wall clock: with the master silent, the world
stopped for seconds and a frozen host's load controller never timed out)."""

from __future__ import annotations

import time

import can

from bench.backends.served import private_group
from bench.config import DEFAULT_BENCH_CONFIG, load_config
from bench.session.serve import open_served_bench


def test_a_burst_of_wake_ups_then_silence_keeps_the_world_on_the_wall_clock() -> None:
    group = private_group()
    served = open_served_bench(load_config([DEFAULT_BENCH_CONFIG], (), ("bench",)), "sim.toml",
                               can_channel=group)
    sender = can.Bus(interface="udp_multicast", channel=group)
    try:
        served.bench.start()
        world = served.realtime.start()
        assert world.period_s == 0.01  # a drive frame period: woken by the CAN socket
        burst_end = time.perf_counter() + 0.5
        while time.perf_counter() < burst_end:  # about 2,000 wake-ups in half a second
            sender.send(can.Message(arbitration_id=0x7FF, data=b"\0", is_extended_id=False))
            time.sleep(0.00025)
        start_wall, start_world = time.perf_counter(), served.bench.world.time_s
        time.sleep(1.5)  # silence: idle after 1 s, then 50 ms batches
        advanced = served.bench.world.time_s - start_world
        elapsed = time.perf_counter() - start_wall
        assert advanced >= elapsed - 0.2, (advanced, elapsed)  # at most a batch and a stall
        assert world.overruns == 0, world.skipped_s
    finally:
        sender.shutdown()
        served.close()
