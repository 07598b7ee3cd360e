"""Synthetic catalogue entries (through the catalogue's own API), for the store tests and the
benchmark: deterministic from their index (no random process)."""

from __future__ import annotations

import uuid

from bench.catalogue.entry import CheckRow, Entry

PROTOCOLS = ("step-load", "load-sweep", "ramp", "hold")
STATUSES = ("success", "success", "success", "fail", "abort")
T0_NS = 1_790_000_000_000_000_000  # 2026-09-21


def entry(i: int, *, writer: str = "w", dut_count: int = 50, benches: int = 4) -> Entry:
    """The ``i``-th synthetic run: DUT ``M-<i mod dut_count>``, one run a minute."""
    status = STATUSES[i % len(STATUSES)]
    ripple = 8.0 + (i % 40) / 10.0
    return Entry(
        id=str(uuid.uuid4()), protocol=PROTOCOLS[i % len(PROTOCOLS)], status=status,
        start_time_ns=T0_NS + i * 60_000_000_000, run_dir=f"/runs/{writer}-{i}",
        recording=f"/runs/{writer}-{i}/run.mcap", reason=f"synthetic {writer} {i}",
        duration_s=5.0, dut_serial=f"M-{i % dut_count:04d}", dut_model="hub72v",
        operator="tester", bench_id=f"bench-{i % benches}", backend="sim", host=writer,
        software_version="0.1.0", config_sha256="0" * 64, clock="virtual", seed=0,
        metrics={"loaded.torque_ripple_pct": ripple, "speed_dip_rad_s": 28.0 + i % 3},
        checks=[CheckRow("loaded_torque_mean", status == "success", 100.0, 98.0, 102.0, "Nm")],
        record={"synthetic": i},
    )
