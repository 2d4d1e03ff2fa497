"""The tuner's pieces without flights: objectives, front and knee, variables, apply (design.md §7.2)."""

from __future__ import annotations

import shlex

import numpy as np
import pytest

from autopilot.params.store import ParamStore
from gcs_scripts.analysis.objectives import WEIGHTS, itae_ise
from gcs_scripts.analysis.scoring import AXES, PAPER_TABLE4_RMSE
from gcs_scripts.batch.executor import JobResult
from gcs_scripts.batch.jobs import FlightJob
from gcs_scripts.navig8 import _parser
from gcs_scripts.tuning.apply import apply_point, is_connection, pick
from gcs_scripts.tuning.evaluate import PENALTY, EvalSpec, combine, jobs_for
from gcs_scripts.tuning.front import knee_index, non_dominated
from gcs_scripts.tuning.variables import TABLE2, default_names, parse_variables


def test_objectives_of_a_constant_error_are_the_closed_form_integrals():
    t = np.arange(0, 1001) * 0.01                      # 10 s at 100 Hz
    e = np.tile([0.01, -0.02, 0.003, 0.001, -0.002], (t.size, 1))
    itae, ise = itae_ise(t, e)
    w = np.abs(e[0]) * WEIGHTS
    assert itae == pytest.approx(w.sum() * np.sum(t) * 0.01, rel=1e-12)
    assert ise == pytest.approx((w**2).sum() * t.size * 0.01, rel=1e-12)


def test_every_axis_weighs_one_over_its_table4_rmse_so_a_table4_sized_error_counts_the_same():
    t = np.arange(0, 101) * 0.01
    per_axis = []
    for i, a in enumerate(AXES):
        e = np.zeros((t.size, 5))
        e[:, i] = PAPER_TABLE4_RMSE[a]
        per_axis.append(itae_ise(t, e))
    assert np.allclose(per_axis, per_axis[0], rtol=1e-12)


def test_a_non_finite_error_scores_infinitely_bad_and_a_zero_error_scores_zero():
    t = np.arange(0, 11) * 0.01
    e = np.zeros((11, 5))
    assert itae_ise(t, e) == (0.0, 0.0)
    e[3, 1] = np.nan
    assert itae_ise(t, e) == (float("inf"), float("inf"))
    with pytest.raises(ValueError):
        itae_ise(t, np.zeros((10, 5)))


def test_the_front_is_exactly_the_non_dominated_points_and_the_knee_is_the_bend():
    F = np.array([[1.0, 10.0], [2.0, 4.0], [3.0, 3.0], [10.0, 1.0], [3.0, 5.0], [2.0, 4.0]])
    idx = non_dominated(F)
    assert list(idx) == [0, 1, 2, 3]                  # (3, 5) dominated by (2, 4); duplicate dropped
    front = F[idx]
    for i in range(len(front)):                       # invariant: no front point dominates another
        for j in range(len(front)):
            assert not (np.all(front[j] <= front[i]) and np.any(front[j] < front[i]))
    assert knee_index(front) in (1, 2)                # the corner, not an extreme
    assert knee_index(np.array([[1.0, 2.0]])) == 0


def test_default_variables_are_table2s_outer_loop_gains_with_the_y_row_of_the_flown_lateral_law(tmp_path):
    indi = ParamStore.load(values_path=tmp_path / "none.yaml", persist=False)
    names = default_names(indi)
    assert len(names) == 14 and {"NI_LAT_INDI_P", "NI_LAT_INDI_D"} <= set(names)
    paper = ParamStore.load(values_path="params/paper-table2.yaml", persist=False)
    assert set(default_names(paper)) == set(TABLE2)
    for v in parse_variables([], paper):
        spec = paper.specs[v.name]
        assert spec.min <= v.lo < TABLE2[v.name] < v.hi <= spec.max
        assert v.lo == pytest.approx(0.5 * TABLE2[v.name]) and v.hi == pytest.approx(2 * TABLE2[v.name])


def test_variables_take_the_schema_range_or_explicit_bounds_and_refuse_bad_ones(tmp_path):
    store = ParamStore.load(values_path=tmp_path / "none.yaml", persist=False)
    v = parse_variables(["NI_POS_X_P", "NI_POS_Z_D=1:4"], store)
    assert (v[0].lo, v[0].hi) == (store.specs["NI_POS_X_P"].min, store.specs["NI_POS_X_P"].max)
    assert (v[1].lo, v[1].hi) == (1.0, 4.0)
    bad_items = (["NOPE"], ["NI_POS_Z_D=4:1"], ["NI_POS_Z_D=1"], ["NI_POS_Z_D=-1:4"], ["NI_POS_X_P"] * 2)
    for bad in bad_items:
        with pytest.raises(ValueError):
            parse_variables(bad, store)


def test_every_individual_flies_the_same_seeds_and_plants_common_random_numbers():
    spec = EvalSpec(names=("NI_POS_X_P",), seeds=(1, 2, 3), robust=True, duration_s=5.0)
    a, b = jobs_for(spec, [3.1]), jobs_for(spec, [4.0])
    assert [(j.seed, j.plant) for j in a] == [(j.seed, j.plant) for j in b]
    assert len(a) == 3 * 5 and a[0].plant == ()
    assert a[0].param_overrides == (("NI_POS_X_P", float(np.float32(3.1))),)


def _res(i, outcome="ok", itae=1.0, ise=2.0, sat=0, error=None):
    value = None if error else {"outcome": outcome, "itae": itae, "ise": ise, "saturated_steps": sat,
                                "n_samples": 100, "rmse": dict.fromkeys(AXES, 0.01)}
    return JobResult(i, value, error, 1)


def test_objectives_average_over_flights_and_any_failed_flight_is_penalised():
    assert combine([_res(0, itae=1.0, ise=2.0), _res(1, itae=3.0, ise=4.0, sat=10)]) == (2.0, 3.0, 0.1, True)
    for bad in (_res(1, outcome="diverged"), _res(1, outcome="failsafe:estimator"),
                _res(1, error="RuntimeError: x")):
        assert combine([_res(0), bad]) == (PENALTY, PENALTY, 1.0, False)


def test_apply_writes_a_values_file_the_store_loads_with_the_base_profile_under_it(tmp_path):
    point = {"params": {"NI_POS_X_P": 4.25, "NI_ATT_R_D": 17.5}, "objectives": {"itae": 1.0, "ise": 2.0},
             "generation": 3}
    out = tmp_path / "tuned.yaml"
    apply_point(point, str(out), "params/paper-table2.yaml", progress=lambda _s: None)
    store = ParamStore.load(values_path=out, persist=False)
    assert not store.load_problems
    assert store.get("NI_POS_X_P") == pytest.approx(4.25) and store.get("NI_ATT_R_D") == pytest.approx(17.5)
    assert store.get("NI_LAT_LAW") == 0 and store.get("NI_NN_EN") == 1      # the base profile kept
    assert is_connection("udp:127.0.0.1:14540") and not is_connection(str(out))


def test_pick_chooses_the_knee_or_an_extreme_or_an_index():
    pts = [{"objectives": {"itae": 1.0, "ise": 9.0}}, {"objectives": {"itae": 2.0, "ise": 3.0}},
           {"objectives": {"itae": 5.0, "ise": 1.0}}]
    assert pick(pts, 1, "knee") is pts[1]
    assert pick(pts, 1, "itae") is pts[0] and pick(pts, 1, "ise") is pts[2] and pick(pts, 1, "2") is pts[2]
    with pytest.raises(ValueError):
        pick(pts, 1, "9")
    with pytest.raises(ValueError):
        pick([], None, "knee")


def test_a_jobs_command_is_a_valid_navig8_fly_line_with_every_float_exact():
    job = FlightJob(case="paper", wind="dryden", seed=42, duration_s=20.0,
                    params_path="params/paper-table2.yaml", param_overrides=(("NI_POS_X_P", 0.1 + 0.2),),
                    plant=("mass=x1.1000000000000001",),
                    sim=("sensors.fix_latency=0.012345678901234568",))
    args = _parser().parse_args(shlex.split(job.command())[1:])
    assert args.case == "paper" and args.in_process and args.wind == "dryden" and args.seed == 42
    assert args.set == [f"NI_POS_X_P={0.1 + 0.2!r}"] and float(args.set[0].split("=")[1]) == 0.1 + 0.2


def test_no_worse_makes_any_axis_above_table2s_rmse_infeasible_and_a_failed_flight_always():
    from gcs_scripts.tuning.nsga import TuneConfig, _constraint, new_state
    from gcs_scripts.tuning.variables import Variable

    cfg = TuneConfig(variables=(Variable("NI_POS_X_P", 1.0, 6.0),), spec=EvalSpec(names=("NI_POS_X_P",)),
                     pop=4, gen=1, no_worse=True)
    state = new_state(cfg)
    state.reference = {"ok": True, "rmse": dict.fromkeys(AXES, 0.01)}
    rec = {"ok": True, "saturation": 0.2, "rmse": dict.fromkeys(AXES, 0.01)}
    assert _constraint(state, rec) == 0.0                           # equal: feasible (saturation ignored)
    rec["rmse"] = {**rec["rmse"], "theta": 0.0125}
    assert _constraint(state, rec) == pytest.approx(0.25)           # theta 25 % worse
    assert _constraint(state, {"ok": False}) == 1.0
    free = new_state(TuneConfig(variables=cfg.variables, spec=cfg.spec, pop=4, gen=1))
    assert _constraint(free, rec) == 0.0
