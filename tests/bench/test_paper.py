"""``bench paper`` (short): every number of its table comes from the run's own files.

The checks recompute the table's values from the recordings the run wrote, with the plain
``mcap`` reader and numpy, and show that changing a configuration value moves them.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from bench.errors import ConfigError
from bench.paper import CLAIMS, PaperOptions, reproduce_paper
from bench.paper.claims import MEASURABLE_GROWTH_PCT, VERDICTS

QUICK = 3.0  # s: the CI duration (loaded window [2.5 s, 3 s))
SEEDS = 2


def columns(path: Path, topic: str) -> dict[str, np.ndarray]:
    """One topic of an MCAP as numpy columns, decoded with the plain mcap reader."""
    values: dict[str, list[float]] = {}
    with path.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _s, _c, _m, proto in reader.iter_decoded_messages(topics=[topic]):
            for field in proto.DESCRIPTOR.fields:
                values.setdefault(field.name, []).append(getattr(proto, field.name))
    return {k: np.asarray(v) for k, v in values.items()}


def reproduce(out: Path, **options: object) -> tuple[dict, dict]:
    result = reproduce_paper(out, PaperOptions(duration_s=QUICK, **options), seeds=SEEDS)
    claims = {row["number"]: row for row in result.claims}
    return claims, result.measured


@pytest.fixture(scope="module")
def baseline(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict, dict]:
    out = tmp_path_factory.mktemp("paper") / "out"
    claims, measured = reproduce(out)
    return out, claims, measured


def test_the_short_run_writes_the_report_and_every_claim(baseline) -> None:
    out, claims, _ = baseline
    assert sorted(claims) == [c.number for c in CLAIMS]
    report = (out / "report.md").read_text()
    for name in ("figures/fig04_torque.png", "figures/fig05_speed.png",
                 "figures/fig06_torque_speed.png", "replay/fig10_ft.png", "replay/fig16_z2.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
        assert f"]({name})" in report
    stored = json.loads((out / "paper.json").read_text())
    assert [row["number"] for row in stored["claims"]] == sorted(claims)
    for row in claims.values():
        assert row["status"] in VERDICTS
        assert f"| {row['number']} | {row['section']} |" in report
        if row["status"] != "agrees":  # a reason and a note for every row that is not plain
            assert row["reason"] and "{" not in row["reason"], row["number"]
            assert row["note"] and "{" not in row["note"], row["number"]  # templates filled
            assert f"- Note {row['number']}, {row['status']}: {row['reason']}" in report
        else:
            assert row["reason"] is None and row["note"] is None
    assert str(out) not in report and str(Path.cwd()) not in report  # no machine path
    assert str(out) not in (out / "paper.json").read_text()
    assert str(out) not in (out / "replay" / "replay.json").read_text()


def test_rows_computed_from_the_papers_own_inputs_say_so(baseline) -> None:
    _, claims, _ = baseline
    for number in (1, 2, 3, 5):  # eq. (7)-(8) from the config; F = 0; the commanded load
        assert claims[number]["status"] == "agrees (by construction)", number
    for number in (4, 9, 10, 12):
        assert claims[number]["status"] == "agrees (calibrated)", number


def test_claim_19_is_judged_on_the_ripple_alone(baseline) -> None:
    _, claims, measured = baseline
    row = claims[19]
    assert row["ours"] == pytest.approx(measured["rip_ft_rms"] - measured["rip_fn_rms"])
    small = max(abs(measured["rip_ft_rms"]), abs(measured["rip_fn_rms"])) < MEASURABLE_GROWTH_PCT
    assert row["status"] == ("not measurable" if small else
                             "agrees" if row["ours"] > 0 else "differs")
    assert measured["vib_ft_rms"] > 5  # the full torque's static push, which is not the ripple


def test_without_ripple_claim_19_is_not_measurable(baseline, tmp_path: Path) -> None:
    _, _, measured = baseline
    no_ripple = ("ripple.cogging_amplitude_nm=0", "ripple.flux_h5_pu=0", "ripple.flux_h7_pu=0",
                 "ripple.current_offset_a=0", "ripple.current_gain_error=0")
    claims, flat = reproduce(tmp_path / "flat", bench_overrides=no_ripple)
    assert flat["bench_torque_ripple_pct"] < measured["bench_torque_ripple_pct"] / 2
    assert abs(flat["rip_ft_rms"]) < MEASURABLE_GROWTH_PCT
    assert abs(flat["rip_fn_rms"]) < MEASURABLE_GROWTH_PCT
    assert claims[19]["status"] == "not measurable"
    assert "less than" in claims[19]["reason"]
    assert claims[12]["status"] == "differs"  # and the 10 % torque ripple is gone


@pytest.mark.parametrize(("ft", "fn", "verdict"), [
    (3.0, 1.0, "agrees"), (1.0, 3.0, "differs"), (-0.02, 0.09, "not measurable"),
    (math.nan, 0.0, "not measurable"),
])
def test_claim_19_verdict_follows_the_measurements(ft: float, fn: float, verdict: str) -> None:
    claim = next(c for c in CLAIMS if c.number == 19)
    measured = {"rip_ft_rms": ft, "rip_fn_rms": fn, "rip_ft_minus_fn_rms_growth": ft - fn}
    status, reason = claim.verdict(measured)
    assert status == verdict
    assert (reason is None) == (verdict == "agrees")


def test_bench_numbers_are_the_recorded_sensor_data(baseline) -> None:
    out, claims, _ = baseline
    sensor = columns(out / "bench" / "run.mcap", "/bench/sensor")
    t, torque, speed = sensor["t_s"], sensor["torque_nm"], sensor["speed_rad_s"]
    last_tick = QUICK - 0.01  # 100 Hz ticks; the safe sequence follows
    no_load = (t >= 1.0) & (t < 1.5)
    samples = columns(out / "bench" / "run.mcap", "/bench/sensor_samples")  # the ripple: 2 kHz
    in_window = (samples["t_s"] >= 2.5) & (samples["t_s"] <= last_tick + 1e-9)
    loaded_samples = samples["torque_nm"][in_window]
    ripple = np.ptp(loaded_samples) / loaded_samples.mean() * 100
    assert claims[12]["ours"] == pytest.approx(ripple, rel=1e-9)
    loaded_speed = samples["speed_rad_s"][in_window]
    assert claims[9]["ours"] == pytest.approx(
        np.ptp(loaded_speed) / loaded_speed.mean() * 100, rel=1e-9)
    assert claims[10]["ours"] == pytest.approx(torque[no_load].mean(), rel=1e-9)
    reached = t[np.flatnonzero(speed >= 99.0)[0]] - t[0]
    assert claims[7]["ours"] == pytest.approx(reached, abs=1e-9)


def test_model_numbers_are_the_recorded_ground_truth(baseline) -> None:
    out, claims, _ = baseline
    truth = columns(out / "model" / "run.mcap", "/sim/motor")
    t, te, omega = truth["t_s"], truth["te_nm"], truth["omega_rad_s"]
    assert t[-1] == pytest.approx(QUICK)
    assert claims[5]["ours"] == pytest.approx(te[t >= 2.5].mean(), rel=1e-12)
    assert claims[3]["ours"] == pytest.approx(te[(t >= 1.0) & (t < 1.5)].mean(), abs=1e-12)
    assert claims[4]["ours"] == pytest.approx(t[np.flatnonzero(omega >= 99.0)[0]] - t[0])


def test_vibration_numbers_are_the_replayed_series(baseline) -> None:
    out, claims, measured = baseline
    path = out / "replay" / "replay.mcap"
    with_, without = columns(path, "/replay/series/with"), columns(path, "/replay/series/without")
    t = with_["t_s"]

    def growth(field: str, centre: float) -> float:
        inside = np.abs(t - centre) <= 0.1 + 1e-12
        peak0 = np.max(np.abs(without[field][inside]))
        return 100 * (np.max(np.abs(with_[field][inside])) - peak0) / peak0

    assert claims[13]["ours"] == pytest.approx(growth("ft_n", 0.1), rel=1e-9)
    assert claims[14]["ours"] == pytest.approx(growth("ft_n", 1.7), rel=1e-9)
    assert claims[15]["ours"] == pytest.approx(growth("fn_n", 1.7), rel=1e-9)
    assert claims[17]["ours"] == pytest.approx(growth("z1dd_m_s2", 1.7), rel=1e-9)
    # Fe of the replay is the bench's recorded ground-truth torque over r
    motor = columns(out / "bench" / "run.mcap", "/sim/motor")
    replay_input = columns(path, "/replay/series/input")
    n = replay_input["t_s"].size
    np.testing.assert_allclose(replay_input["torque_nm"], motor["te_nm"][:n])
    np.testing.assert_allclose(replay_input["fe_n"], motor["te_nm"][:n] / 0.3)
    low, high = claims[14]["seed_range"]
    assert low <= claims[14]["ours"] <= high
    assert measured["seeds_last"] == SEEDS - 1
    # eq. (2) and (4): m2 z2'' = Fn, so the two growth rates are one
    assert claims[18]["ours"] == pytest.approx(claims[15]["ours"], rel=1e-6)


def test_the_same_options_give_the_same_numbers(baseline, tmp_path: Path) -> None:
    _, claims, _ = baseline
    again, _ = reproduce(tmp_path / "again")
    for number, row in claims.items():
        assert again[number]["ours"] == row["ours"] or (
            math.isnan(row["ours"]) and math.isnan(again[number]["ours"])), number


def test_changing_a_config_value_moves_the_numbers(baseline, tmp_path: Path) -> None:
    _, claims, _ = baseline
    changed, _ = reproduce(
        tmp_path / "changed",
        bench_overrides=("ripple.flux_h5_pu=0.03", "vehicle.motor_mass_kg=40",
                         "mechanics.drag_torque_nm=4"),
    )
    assert changed[12]["ours"] > claims[12]["ours"] + 3  # more 6th-order ripple
    assert changed[10]["ours"] == pytest.approx(4.0, abs=0.3)  # the no-load torque is the drag
    for number in (13, 14, 15, 16, 17, 18):  # another unsprung mass, another vibration
        assert changed[number]["ours"] != claims[number]["ours"]
    assert changed[1]["ours"] == claims[1]["ours"]  # eq. (7) does not depend on them


def test_a_run_too_short_for_the_loaded_window_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no loaded window"):
        reproduce_paper(tmp_path / "out", PaperOptions(duration_s=2.0))


RIPPLE_STUDY = """
[study]
name = "one-run"
run = "vibration"
[study.base]
"road.class" = "B"
"road.speed_m_s" = 30.0
"window.early_s" = 0.1
"window.late_s" = 1.7
[study.cases.ripple-only]
"torque.ripple_only" = true
"""


def test_paper_replay_and_study_agree_on_the_ripple_of_one_run(baseline, tmp_path: Path,
                                                               capsys) -> None:
    """One definition of the ripple: `bench paper`'s ripple-alone numbers, `bench replay
    --ripple-only` and a study point with `torque.ripple_only` on the same recorded torque."""
    from bench.cli import main
    from bench.recording import read_recording
    from bench.study.plan import resolve
    from bench.study.points import vibration_metrics
    from bench.study.spec import load_study

    out, _, measured = baseline
    run = out / "bench" / "run.mcap"
    capsys.readouterr()
    assert main(["replay", str(run), "--torque", "truth", "--ripple-only", "--seed", "0",
                 "--json", "--out", str(tmp_path / "replay")]) == 0
    replay = json.loads(capsys.readouterr().out)
    study_file = tmp_path / "s.toml"
    study_file.write_text(RIPPLE_STUDY)
    task = next(t for t in resolve(load_study(study_file)).tasks if t.seed == 0)
    truth = read_recording(run).topics["/sim/motor"]
    study = vibration_metrics(task, (truth["t_s"], truth["te_nm"]))
    for name in ("ft", "z1dd", "fn"):
        for label, centre in (("early", "0.1"), ("late", "1.7")):
            paper = measured[f"rip_{name}_peak_{label}"]
            assert replay["signals"][name]["peak_growth_pct"][centre] == pytest.approx(paper)
            assert study[f"{name}.peak_growth_pct.{label}"] == pytest.approx(paper)
        assert replay["signals"][name]["rms_growth_pct"] == pytest.approx(
            measured[f"rip_{name}_rms"])
    # the ripple alone has no load step: a tyre-load growth near zero early, where it was +11 %
    # with the trace's global mean removed
    assert abs(measured["rip_ft_peak_early"]) < 2.0
