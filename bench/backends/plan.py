"""The bench plan: a bench configuration resolved once per run (``BenchPlan.resolve``).

Everything derived from ``[rs485]``, ``[bench]`` and the profiles is computed here, once: each
instrument's profile, unit and serial settings (``devices``), the sensor's sample plan, the
shared line's poll plan from each driver's real read sizes (its profile's blocks, the sample
read when it shares the line, the ``[[instruments]]``' turn), the line budgets (a line that
cannot carry its tick is the ``ConfigError`` of pre-flight), the clock kind and the host PI's
gains. ``prepare`` builds it; the backends, the runner (``bench.run.RunPlan``), ``bench check``
and ``bench doctor`` take it, so the budget the loop enforces is the budget pre-flight checked.
"""

from __future__ import annotations

from dataclasses import dataclass

from bench.backends.base import PollPlan
from bench.backends.line_budget import (
    LineBudget,
    SamplePlan,
    check_line_budgets,
    line_budgets,
    main_plan,
    sample_plan,
    samples_off_reason,
)
from bench.clocks import ClockKind
from bench.config.schema import Config
from bench.config.sections import LimitsSection
from bench.devices import DeviceSetting, device_settings
from bench.instruments import HEARTBEAT_ROLES, ROSTER


@dataclass(frozen=True)
class PiGains:
    """The host torque PI of ``[bench.torque_loop]`` with the brake's feed-forward curve."""

    period_s: float
    kp_a_per_nm: float
    ki_a_per_nm_s: float
    max_current_a: float
    rate_limit_a_s: float
    feed_forward: bool
    rated_torque_nm: float
    rated_current_a: float
    saturation_current: float


@dataclass(frozen=True)
class BenchPlan:
    """One bench configuration, resolved."""

    config: Config
    source: str  # the config file as the user named it (the errors' first word)
    clock: ClockKind
    devices: dict[str, DeviceSetting]  # role key -> profile, unit, serial settings
    samples: SamplePlan | None  # [rs485.samples], None when off
    samples_off: str | None  # why samples configured on are not read (a warning), else None
    poll: PollPlan  # the shared line's transactions of a tick
    budgets: tuple[LineBudget, ...]  # every line's busiest tick against its share
    pi: PiGains
    heartbeats: dict[str, bool]  # role key -> its heartbeat tells fresh from stale
    # role key -> how long it may go without a fresh reading, s (the config's ticks, once)
    stale_limits_s: dict[str, float]

    @classmethod
    def resolve(cls, config: Config, source: str, clock: ClockKind = "virtual", *,
                check: bool = True) -> BenchPlan:
        """The plan of ``config``; ConfigError (naming ``source`` and the key) for a bad
        profile, a sample plan that cannot be, or (``check``) a tick a line cannot carry
        (``bench doctor`` measures the line instead of refusing it)."""
        bench = config.bench
        assert bench is not None
        devices = device_settings(config.rs485, source)
        samples = sample_plan(config, source, devices)
        poll = main_plan(samples, config, devices)
        budgets = line_budgets(config, samples, poll)
        if check:
            check_line_budgets(config, source, samples, poll, budgets)
        loop, brake = bench.torque_loop, config.brake
        pi = PiGains(period_s=1.0 / bench.tick_hz, kp_a_per_nm=loop.kp_a_per_nm,
                     ki_a_per_nm_s=loop.ki_a_per_nm_s,
                     max_current_a=loop.max_current_a or brake.max_current,
                     rate_limit_a_s=loop.rate_limit_a_s, feed_forward=loop.feed_forward,
                     rated_torque_nm=brake.rated_torque_nm,
                     rated_current_a=brake.rated_current_a,
                     saturation_current=brake.saturation_current)
        heartbeat = config.rs485.heartbeat
        return cls(config=config, source=source, clock=clock, devices=devices, samples=samples,
                   samples_off=samples_off_reason(config, source, samples, devices), poll=poll,
                   budgets=tuple(budgets), pi=pi,
                   heartbeats={r.key: getattr(heartbeat, r.key) for r in HEARTBEAT_ROLES},
                   stale_limits_s={r.key: r.stale_limit_s(config.limits, 1.0 / bench.tick_hz)
                                   for r in ROSTER})

    @property
    def tick_hz(self) -> float:
        assert self.config.bench is not None
        return self.config.bench.tick_hz

    @property
    def limits(self) -> LimitsSection:
        return self.config.limits

    @property
    def bus_budget_fraction(self) -> float:
        assert self.config.bench is not None
        return self.config.bench.bus_budget_fraction
