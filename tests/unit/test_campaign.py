"""Campaign sampling and report without flights (design.md §7.4)."""

from __future__ import annotations

import pytest

from autopilot.model.airframe import ConfigError
from gcs_scripts.analysis.scoring import AXES
from gcs_scripts.batch.executor import JobResult
from gcs_scripts.campaign.config import load_campaign, nominal_jobs, sample_run
from gcs_scripts.campaign.report import failure_kind, summarise

MARGINS = "params/campaigns/margins.yaml"


def test_run_i_is_sampled_from_the_campaign_seed_alone_whatever_the_number_of_runs():
    c = load_campaign(MARGINS)
    first = [sample_run(c, i) for i in range(20)]
    again = [sample_run(c, i) for i in range(40)][:20]
    assert first == again
    assert len({j for j, _ in first}) == 20                      # distinct flights


def test_one_at_a_time_perturbs_exactly_one_entry_within_its_distribution():
    c = load_campaign(MARGINS)
    lo_hi = {f"{e.kind}.{e.name}": e.args for e in c.entries}
    seen = set()
    for i in range(200):
        job, sampled = sample_run(c, i)
        assert len(sampled) == 1
        (key, val), = sampled.items()
        v = next(iter(val.values()))
        assert lo_hi[key][0] <= v <= lo_hi[key][1]
        seen.add(key)
        assert job.wind == ("dryden" if key == "sim.wind.dryden_mean" else "paper")
        assert 1 <= job.seed <= 1_000_000
    assert seen == set(lo_hi)                                     # 200 runs reach every row


def test_sampled_values_are_written_exactly_into_the_flight_specs():
    c = load_campaign(MARGINS)
    for i in range(50):
        job, sampled = sample_run(c, i)
        (key, val), = sampled.items()
        how, v = next(iter(val.items()))
        specs = job.plant + job.sim
        if key.startswith("plant.") and how == "factor":
            assert specs == (f"{key[6:]}=x{v!r}",) and float(specs[0].split("=x")[1]) == v
        if key == "sim.sensors.gyro_noise,sensors.accel_noise":
            assert float(specs[0].split("=")[1]) == v * 0.003 and float(specs[1].split("=")[1]) == v * 0.03


def test_nominal_flights_are_the_unperturbed_plant_on_the_nominal_seeds():
    c = load_campaign(MARGINS)
    nom = nominal_jobs(c)
    assert [j.seed for j in nom] == [1, 2, 3, 4, 5]
    assert all(j.plant == () and j.sim == () and j.wind == "paper" for j in nom)


@pytest.mark.parametrize("text, why", [
    ("bogus: 1\n", "unknown keys"),
    ("mode: sideways\n", "mode"),
    ("plant:\n  mass: {factor: {uniform: [2, 1]}}\n", "lo <= hi"),
    ("plant:\n  mass: {scale: {uniform: [1, 2]}}\n", "factor"),
    ("sim:\n  sensors.nope: {value: {uniform: [0, 1]}}\n", "no such entry"),
    ("plant:\n  mass: {factor: {poisson: [1, 2]}}\n", "distribution"),
])
def test_a_malformed_config_is_one_clear_error(tmp_path, text, why):
    p = tmp_path / "c.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=why):
        load_campaign(p)


def _r(i, outcome="ok", rmse=0.01, error=None):
    if error:
        return JobResult(i, None, error, 2)
    return JobResult(i, {"outcome": outcome, "rmse": dict.fromkeys(AXES, rmse),
                         "max_abs_error": dict.fromkeys(AXES, rmse)}, None, 1)


def test_failures_are_counted_by_kind_and_listed_first_among_the_worst_with_their_command(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("seed: 3\nduration: 5\nnominal: {seeds: [1]}\nworst: 3\n")
    c = load_campaign(p)
    drawn = [sample_run(c, i) for i in range(5)]
    results = [_r(0), _r(1, "diverged"), _r(2, "failsafe:estimator"), _r(3, error="ZeroDivisionError: x"),
               _r(4, rmse=0.015)]
    assert [failure_kind(r) for r in results] == [None, "diverged", "failsafe", "exception", None]
    rec = summarise(c, [j for j, _ in drawn], [s for _, s in drawn], results, [_r(0, rmse=0.01)])
    assert rec["runs"] == 5 and rec["flown"] == 2
    assert rec["failures"] == {"diverged": 1, "failsafe": 1, "exception": 1, "total": 3, "rate": 0.6}
    assert [w["run"] for w in rec["worst"]] == [1, 2, 3]
    assert rec["worst"][0]["command"].startswith("navig8 fly paper --in-process")
    assert rec["rmse_percentiles"]["x"]["50"] == pytest.approx(0.0125)
    assert rec["within_nominal"] == pytest.approx(0.4)            # runs 0 and 4 (1.5x) of 5


FAULTS = "params/campaigns/faults.yaml"


def test_a_fault_campaign_injects_one_listed_failure_per_run_at_a_sampled_time():
    c = load_campaign(FAULTS)
    seen = set()
    for i in range(40):
        job, sampled = sample_run(c, i)
        (spec,) = job.faults
        pair, _, t = spec.partition("@")
        assert pair in c.fault_specs and 10.0 <= float(t) <= 140.0
        assert sampled["fault"] == {"spec": pair, "t_s": float(t)} and f"--fault {spec}" in job.command()
        seen.add(pair)
        assert sample_run(c, i)[0] == job
    assert len(seen) > 10


@pytest.mark.parametrize("faults, why", [
    ("{specs: [motor:9=stuck], time: {uniform: [1, 2]}}", "out of range"),
    ("{specs: [gyro=delayed], time: {uniform: [1, 2]}}", "no meaning"),
    ("{specs: [mag=off]}", "faults needs"),
    ("{specs: [mag=off], time: {bogus: [1, 2]}}", "distribution"),
])
def test_a_malformed_fault_section_is_one_clear_error(tmp_path, faults, why):
    p = tmp_path / "c.yaml"
    p.write_text(f"seed: 1\nmode: joint\nfaults: {faults}\n")
    with pytest.raises(ConfigError) as e:
        load_campaign(p)
    assert why in str(e.value)
