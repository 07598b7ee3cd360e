"""Bench backends: ``sim`` (the emulated instruments over a pty and a python-can bus, around
the simulated world) and ``hardware`` (the configured ports), with identical driver code. In
real time the ``sim`` backend is the hardware backend against ``bench sim serve`` in a child
process (``bench.backends.served``), as a real bench runs; on the virtual clock it is in-process."""

from __future__ import annotations

from bench.backends.base import Backend, PollPlan, check_tick_rate
from bench.backends.plan import BenchPlan, PiGains
from bench.config import LoadedConfig


def open_backend(plan: BenchPlan, loaded: LoadedConfig) -> Backend:
    """The backend ``[bench] backend`` names, on the plan's clock, its instruments identified
    and ready (the ``sim`` backend in real time: served by a child process, ``loaded`` its
    config; the hardware backend's drivers against it resolve its own, served, ports)."""
    config = plan.config
    assert config.bench is not None
    if config.bench.backend == "hardware":
        from bench.backends.hardware import HardwareBackend

        return HardwareBackend(config, plan.source, plan=plan)
    if plan.clock == "realtime":
        from bench.backends.served import ServedSimBackend

        return ServedSimBackend(plan, loaded)
    from bench.backends.sim import SimBackend

    return SimBackend(config, plan.clock, plan.source, plan=plan)


__all__ = ["Backend", "BenchPlan", "PiGains", "PollPlan", "check_tick_rate", "open_backend"]
