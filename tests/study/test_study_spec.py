"""The study file is validated like every config: one error line naming file and key, exit 3."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.errors import ConfigError
from bench.study.design import design_points
from bench.study.plan import resolve
from bench.study.spec import load_study
from tests.study.helpers import write_study

BAD = [
    ('run = "vibration"', 'run = "wind"', "study.run", "must be one of"),
    ('seeds = 2', 'seeds = 0', "study.seeds", "must be >= 1"),
    ('"vehicle.motor_mass_kg" = [10.0, 30.0]', '"vehicle.motor_mass_kg" = [10.0, -3.0]',
     'study.axes."vehicle.motor_mass_kg"', "vehicle.motor_mass_kg: must be >= 0"),
    ('"vehicle.motor_mass_kg" = [10.0, 30.0]', '"vehicle.bogus_kg" = [10.0]',
     'study.axes."vehicle.bogus_kg"', "vehicle.bogus_kg: unknown key"),
    ('"road.class" = ["A", "C"]', '"road.class" = ["A", "Q"]', 'study.axes."road.class"',
     "road.class: must be one of"),
    ('"road.class" = ["A", "C"]', '"road.wet" = [true]', 'study.axes."road.wet"', "unknown key"),
    ('"protocol.duration_s" = 0.4', '"protocol.duration_s" = "long"',
     'study.base."protocol.duration_s"', "expected a number"),
    ('metrics = ["ft.peak_growth_pct", "z1dd.rms_growth_pct"]', 'metrics = ["ft.peak_pct"]',
     "study.metrics.0", "not a metric of a vibration point"),
    ('run = "vibration"\nseeds = 2\nmetrics = ["ft.peak_growth_pct", "z1dd.rms_growth_pct"]',
     'run = "motor"', 'study.base."window.late_s"',
     "only a vibration study takes"),
    ('"road.class" = ["A", "C"]', '"road.class" = ["A", "A"]', 'study.axes."road.class"',
     "repeated value"),
    ('seeds = 2', 'seeds = 2\nsamples = 8', "study.samples", "only random and sobol"),
    ('seeds = 2', 'seeds = 2\ncolour = "red"', "study.colour", "unknown key"),
]


@pytest.mark.parametrize(("old", "new", "key", "message"), BAD)
def test_bad_study_names_file_and_key(tmp_path: Path, old: str, new: str, key: str,
                                      message: str) -> None:
    path = write_study(tmp_path)
    path.write_text(path.read_text().replace(old, new))
    with pytest.raises(ConfigError) as info:
        resolve(load_study(path))
    text = str(info.value)
    assert text.startswith(f"{path}: {key}: ") or text.startswith(f"study.toml: {key}: "), text
    assert message in text


def test_cli_exit_3_one_line(tmp_path: Path, run_cli, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    path = write_study(tmp_path)
    path.write_text(path.read_text().replace("[10.0, 30.0]", "[10.0, -1.0]"))
    result = run_cli("study", str(path), "--out", str(tmp_path / "out"))
    assert result.exit_code == 3
    assert result.stderr.strip().splitlines() == [
        'bench: error: study.toml: study.axes."vehicle.motor_mass_kg": '
        "vehicle.motor_mass_kg: must be >= 0, got -1.0"]
    assert not (tmp_path / "out").exists()  # nothing started


def test_workers_and_scheduler_exclude_each_other(tmp_path: Path, run_cli) -> None:
    result = run_cli("study", str(write_study(tmp_path)), "--workers", "1",
                     "--scheduler", "tcp://127.0.0.1:1")
    assert result.exit_code == 2


def test_unreachable_scheduler_exit_3(tmp_path: Path, run_cli,
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    # Dask retries a refused connection until its timeout: 1 s here, not the command's 10 s
    monkeypatch.setattr("bench.study.runner.CONNECT_TIMEOUT_S", 1.0)
    result = run_cli("study", str(write_study(tmp_path)), "--out", str(tmp_path / "o"),
                     "--scheduler", "tcp://127.0.0.1:9")
    assert result.exit_code == 3
    assert "--scheduler tcp://127.0.0.1:9: cannot connect" in result.stderr


RANDOM = """
[study]
name = "r"
run = "motor"
design = "{design}"
samples = 8
seeds = 1
[study.axes]
"protocol.load_torque_nm" = [20.0, 120.0]
"motor.resistance_ohm" = [0.1, 1.0, "log"]
"""


def test_designs(tmp_path: Path) -> None:
    grid = load_study(write_study(tmp_path))
    points = design_points(grid)
    assert len(points) == 8
    assert points[0] == {"road.class": "A", "vehicle.motor_mass_kg": 10.0,
                         "protocol.load_torque_nm": 50.0}
    assert points[1]["protocol.load_torque_nm"] == 100.0  # the last axis varies fastest
    rnd = load_study(write_study(tmp_path, RANDOM.replace("{design}", "random"), file="r.toml"))
    a, b = design_points(rnd), design_points(rnd)
    assert a == b and len(a) == 8  # seeded by design_seed
    assert all(20.0 <= p["protocol.load_torque_nm"] <= 120.0 for p in a)
    assert all(0.1 <= p["motor.resistance_ohm"] <= 1.0 for p in a)
    sobol = load_study(write_study(tmp_path, RANDOM.replace("{design}", "sobol"), file="s.toml"))
    assert len(design_points(sobol)) == 8 * (2 + 2)  # N (D + 2), first and total order


def test_sobol_needs_power_of_two(tmp_path: Path) -> None:
    text = RANDOM.replace("{design}", "sobol").replace("samples = 8", "samples = 6")
    with pytest.raises(ConfigError, match=r"study\.samples: a sobol design needs a power of 2"):
        load_study(write_study(tmp_path, text))


CASES = """
[study]
name = "c"
run = "vibration"
[study.base]
"protocol.duration_s" = 0.3
[study.axes]
"road.class" = ["A", "B"]
[study.cases.full]
[study.cases.ripple-only]
"torque.ripple_only" = true
[study.cases.start-under-load]
"protocol.step_time_s" = 0.0
"""


def test_cases_are_an_axis_and_motor_runs_are_shared(tmp_path: Path) -> None:
    plan = resolve(load_study(write_study(tmp_path, CASES)))
    assert [p["case"] for p in plan.points[:3]] == ["full", "ripple-only", "start-under-load"]
    assert plan.tasks[1].replay.ripple_only and not plan.tasks[0].replay.ripple_only
    assert plan.tasks[2].config.protocol.step_time_s == 0.0
    # full and ripple-only differ only in the replay's torque key: one motor run for both,
    # on both road classes; start-under-load is another motor run
    assert len({t.motor_key for t in plan.tasks}) == 2
    assert len({t.key for t in plan.tasks}) == len(plan.tasks)


@pytest.mark.parametrize("name", ["ripple-map", "paper-readings"])
def test_shipped_studies_are_valid(repo: Path, name: str) -> None:
    plan = resolve(load_study(repo / "configs" / "studies" / f"{name}.toml"))
    assert plan.study.name == name
    if name == "ripple-map":  # classes A-E, 10-40 m/s, 25-150 Nm, 10-40 kg, both torque readings
        assert len(plan.points) == 5 * 3 * 2 * 2 * 2 and plan.study.section.seeds == 8
        assert len({t.motor_key for t in plan.tasks}) == 2  # one motor run per load level
    else:
        assert len(plan.points) == 5 and plan.study.section.seeds == 32


def test_dashboard_and_scheduler_exclude_each_other(tmp_path: Path, run_cli) -> None:
    result = run_cli("study", str(write_study(tmp_path)), "--dashboard",
                     "--scheduler", "tcp://127.0.0.1:1")
    assert result.exit_code == 2
    assert "--dashboard is the local cluster's: a --scheduler has its own" in result.stderr
