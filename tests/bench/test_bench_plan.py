"""The bench plan: the configuration resolved once per run. Counted over one whole
``bench run`` (config, pre-flight, backend, loop, summary): each derived setting (the
instruments' profiles and units, the sample plan and why it is off, the shared line's poll
plan, the line budgets, the host PI) is computed exactly once; and the poll plan the loop
enforces is the one pre-flight checked."""

from __future__ import annotations

import importlib
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

import bench.backends.line_budget as line_budget
import bench.devices as devices
from bench.run import torque_pi
from bench.session import bench_run

SHORT = ("protocol.duration_s=0.5", "protocol.step_time_s=0.25")
DERIVED: dict[str, Callable[..., Any]] = {
    "device_settings": devices.device_settings,
    "sample_plan": line_budget.sample_plan,
    "samples_off_reason": line_budget.samples_off_reason,
    "main_plan": line_budget.main_plan,
    "line_budgets": line_budget.line_budgets,
    "check_line_budgets": line_budget.check_line_budgets,
    "torque_pi": torque_pi,
}


@pytest.fixture
def counted(monkeypatch: pytest.MonkeyPatch) -> Counter[str]:
    """Every binding of the derived settings' functions in the loaded ``bench`` modules
    replaced by a counting one (a module that imported one by name is covered too)."""
    for lazy in ("bench.backends.sim", "bench.doctor"):  # loaded first: a run loads them late
        importlib.import_module(lazy)
    calls: Counter[str] = Counter()

    def spy(name: str, function: Callable[..., Any]) -> Callable[..., Any]:
        def counting(*args: Any, **kwargs: Any) -> Any:
            calls[name] += 1
            return function(*args, **kwargs)
        return counting

    spies = {id(f): spy(name, f) for name, f in DERIVED.items()}
    for module_name, module in list(sys.modules.items()):
        if module is None or not module_name.startswith("bench"):
            continue
        for attribute, value in list(vars(module).items()):
            if id(value) in spies and callable(value):
                monkeypatch.setattr(module, attribute, spies[id(value)])
    return calls


def test_each_derived_setting_is_computed_once_per_run(tmp_path: Path,
                                                       counted: Counter[str]) -> None:
    seen: list[Any] = []
    original = bench_run.Runner.__init__

    def keep(runner: Any, *args: Any, **kwargs: Any) -> None:
        original(runner, *args, **kwargs)
        seen.append(runner)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(bench_run.Runner, "__init__", keep)
        result, _ = bench_run.execute("step-load", overrides=SHORT, out=tmp_path / "run")
    assert result.ticks == 50
    assert dict(counted) == dict.fromkeys(
        ("device_settings", "sample_plan", "samples_off_reason", "main_plan", "line_budgets",
         "check_line_budgets", "torque_pi"), 1), counted
    (runner,) = seen
    prepared = bench_run.prepare_run("step-load", bench_run.DEFAULT_BENCH_CONFIG, SHORT)
    assert runner.plan.poll == prepared.plan.poll  # the loop's budget is pre-flight's
    assert runner.budget.attempts == 1 + prepared.plan.config.rs485.retries


def test_the_freshness_limits_are_resolved_once_in_seconds() -> None:
    """The config gives the freshness limits in ticks; the plan turns them into seconds at the
    bench's tick rate, and the loop's plan carries those (the supervisor's limits)."""
    from bench.instruments import ROSTER
    from bench.run import RunPlan

    prepared = bench_run.prepare_run("step-load", bench_run.DEFAULT_BENCH_CONFIG,
                                     (*SHORT, "bench.tick_hz=50", "limits.watchdog_ticks=4"))
    limits = prepared.plan.config.limits
    assert prepared.plan.stale_limits_s == {
        r.key: pytest.approx(limits.stale_limit(r.key) / 50.0) for r in ROSTER}
    assert prepared.plan.stale_limits_s["sensor"] == pytest.approx(0.08)
    assert RunPlan.of(prepared.plan).stale_limits_s == prepared.plan.stale_limits_s


def test_the_served_bench_takes_the_runs_plan_with_its_ports_only() -> None:
    """Real time on the simulated bench: the hardware backend's drivers against the served
    child are given the run's plan (nothing resolved again), pointed at the child's ports."""
    from bench.backends.served import served_plan

    prepared = bench_run.prepare_run("step-load", bench_run.DEFAULT_BENCH_CONFIG,
                                     (*SHORT, "rs485.samples.enabled=true"))
    plan = prepared.plan
    assert plan.samples is not None and plan.samples.line == "own"
    where = {"rs485_path": "/served/rs485", "rs485_samples_path": "/served/rs485-samples"}
    served = served_plan(plan, where, "239.64.0.1")
    assert served.devices is plan.devices and served.poll is plan.poll
    assert served.budgets is plan.budgets and served.stale_limits_s is plan.stale_limits_s
    assert served.config.rs485.port == "/served/rs485"
    assert served.samples is not None and served.samples.port == "/served/rs485-samples"
    assert served.config.can.channel == "239.64.0.1"
    assert served.samples.profile is plan.samples.profile
