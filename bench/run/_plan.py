"""What one run's loop is given besides its protocol, backend, clock and recorder: ``RunPlan``.

Built once (``RunPlan.of``) from the bench plan (``bench.backends.plan.BenchPlan``: the config
resolved once); the loop, the poller, the budget and the safe sequence read it and never the
config again: the poll plan whose budget the loop enforces is the one pre-flight checked.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from bench.backends.base import PollPlan
from bench.backends.plan import BenchPlan
from bench.config.sections import LimitsSection
from bench.extra_instruments import ExtraInstruments
from bench.instruments import HEARTBEAT_ROLES
from bench.run._control import TorquePi, torque_pi


@dataclass
class RunPlan:
    """The settings of one run's loop."""

    limits: LimitsSection
    pi: TorquePi
    poll: PollPlan = field(default_factory=PollPlan.standard)
    bus_budget_fraction: float = 0.9
    heartbeats: dict[str, bool] = field(  # role key -> its heartbeat tells fresh from stale
        default_factory=lambda: dict.fromkeys((r.key for r in HEARTBEAT_ROLES), True))
    samples_rate_hz: float | None = None  # the sensor's sample rate ([rs485.samples]), if read
    extras: ExtraInstruments | None = None  # [[instruments]]: read in turn, supervised each tick
    # role key -> its freshness limit, s (None: each role's of ``limits`` at the run's tick)
    stale_limits_s: dict[str, float] | None = None

    @classmethod
    def of(cls, bench: BenchPlan, *, extras: ExtraInstruments | None = None) -> RunPlan:
        """The loop's settings of a resolved bench: its limits, host PI, poll plan, bus budget,
        heartbeats, freshness limits and sample rate; ``extras``: the ``[[instruments]]``,
        opened."""
        return cls(bench.limits, torque_pi(bench.pi), poll=bench.poll,
                   bus_budget_fraction=bench.bus_budget_fraction,
                   heartbeats=dict(bench.heartbeats),
                   samples_rate_hz=bench.samples.rate_hz if bench.samples is not None else None,
                   extras=extras, stale_limits_s=dict(bench.stale_limits_s))
