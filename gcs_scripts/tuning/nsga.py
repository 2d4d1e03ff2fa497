"""NSGA-II over gain vectors with checkpoints and resume (design.md §7.2).

pymoo's NSGA-II in its ask/tell form: each generation asks for ``pop`` gain vectors, flies all
their evaluations as one batch on the execution layer (:mod:`gcs_scripts.batch.executor`),
tells the objectives back. Generation 1 is the initial population: the current gains (the
loaded parameter values) as its first individual, the rest uniform in the bounds from the
run's seed. After every generation the whole state (the algorithm with its random generator,
every evaluation, the flight cache) is pickled to ``DIR/checkpoint.pkl`` atomically and the
outputs rewritten, so an interrupted run (Ctrl-C) leaves a valid partial result and
``--resume`` continues exactly where it stopped: the same front as an uninterrupted run.
"""

from __future__ import annotations

import json
import os
import pickle
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.core.evaluator import Evaluator
from pymoo.core.problem import Problem
from pymoo.problems.static import StaticProblem
from tqdm import tqdm

from gcs_scripts.analysis.scoring import AXES
from gcs_scripts.batch.executor import JobResult
from gcs_scripts.batch.jobs import run_flight
from gcs_scripts.tuning import front as front_mod
from gcs_scripts.tuning.evaluate import EvalSpec, combine, f32, jobs_for
from gcs_scripts.tuning.variables import Variable

__all__ = ["TuneConfig", "TuneState", "run_nsga2", "CHECKPOINT"]

CHECKPOINT = "checkpoint.pkl"
_FORMAT = 1


@dataclass(frozen=True)
class TuneConfig:
    """A tuning run: variables, evaluation, population, generations, seed, constraint."""

    variables: tuple[Variable, ...]
    spec: EvalSpec
    pop: int = 16
    gen: int = 10
    seed: int = 1
    constraint: bool = False
    no_worse: bool = False                    # feasible only with no axis' RMSE above Table 2's
    current: tuple[float, ...] = ()           # the loaded gains: the first individual
    table2: tuple[float, ...] | None = None   # Table 2's gains, scored on the same flights

    def same_problem(self, other: TuneConfig) -> bool:
        """Everything but the number of generations equal (what --resume requires)."""
        return asdict(self) | {"gen": 0} == asdict(other) | {"gen": 0}


@dataclass
class TuneState:
    """What the checkpoint holds."""

    config: TuneConfig
    algorithm: NSGA2
    gen_done: int = 0
    evaluations: list[dict] = field(default_factory=list)
    cache: dict = field(default_factory=dict)        # FlightJob -> JobResult
    reference: dict | None = None                    # Table 2's point
    flights: int = 0


class _Gains(Problem):
    def __init__(self, variables):
        super().__init__(n_var=len(variables), n_obj=2, n_ieq_constr=1,
                         xl=np.array([v.lo for v in variables]), xu=np.array([v.hi for v in variables]))


def _initial(cfg: TuneConfig) -> np.ndarray:
    lo = np.array([v.lo for v in cfg.variables])
    hi = np.array([v.hi for v in cfg.variables])
    rng = np.random.default_rng(cfg.seed)
    X = lo + rng.random((cfg.pop, len(lo))) * (hi - lo)
    if cfg.current:
        X[0] = np.clip(np.asarray(cfg.current, dtype=float), lo, hi)
    return X


def new_state(cfg: TuneConfig) -> TuneState:
    algo = NSGA2(pop_size=cfg.pop, sampling=_initial(cfg), eliminate_duplicates=True)
    algo.setup(_Gains(cfg.variables), termination=("n_gen", 10**9), seed=cfg.seed, verbose=False)
    return TuneState(config=cfg, algorithm=algo)


def _evaluate(state: TuneState, X: np.ndarray, backend, gen: int) -> list[dict]:
    """Fly every uncached job of the gain vectors X; one record per vector."""
    spec = state.config.spec
    per_x = [jobs_for(spec, x) for x in X]
    todo = []
    for jobs in per_x:
        for j in jobs:
            if j not in state.cache and j not in todo:
                todo.append(j)
    if todo:
        results = backend.run(run_flight, todo)
        for j, r in zip(todo, results):
            state.cache[j] = r
        state.flights += len(todo)
    recs = []
    for x, jobs in zip(X, per_x):
        rs: list[JobResult] = [state.cache[j] for j in jobs]
        itae, ise, sat, ok = combine(rs)
        rmse = {a: (float(np.mean([r.value["rmse"][a] for r in rs])) if ok else None) for a in AXES}
        params = {v.name: f32(xi) for v, xi in zip(state.config.variables, x)}
        recs.append({"generation": gen, "params": params,
                     "objectives": {"itae": itae, "ise": ise}, "saturation": sat, "ok": ok, "rmse": rmse,
                     "failures": sorted({r.error or r.value["outcome"] for r in rs
                                         if not r.ok or r.value["outcome"] != "ok"})})
    return recs


def _constraint(state: TuneState, rec: dict) -> float:
    """<= 0 feasible: no failed flight; with --constraint no saturation; with --no-worse no
    axis' mean RMSE above Table 2's on the same flights (the largest relative excess)."""
    cfg = state.config
    if not rec["ok"]:
        return 1.0
    g = rec["saturation"] if cfg.constraint else 0.0
    ref = state.reference
    if cfg.no_worse and ref is not None and ref["ok"]:
        g = max(g, max(rec["rmse"][a] / ref["rmse"][a] - 1.0 for a in AXES))
    return float(g)


def save(state: TuneState, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / (CHECKPOINT + ".tmp")
    with tmp.open("wb") as fh:
        pickle.dump({"format": _FORMAT, "state": state}, fh, protocol=pickle.HIGHEST_PROTOCOL)
        fh.flush()
        os.fsync(fh.fileno())
    tmp.replace(out / CHECKPOINT)


def load(out: Path) -> TuneState:
    with (out / CHECKPOINT).open("rb") as fh:
        data = pickle.load(fh)
    if data.get("format") != _FORMAT:
        raise ValueError(f"{out / CHECKPOINT}: unknown checkpoint format")
    return data["state"]


def front_points(state: TuneState) -> list[dict]:
    """The non-dominated feasible evaluations, sorted by ITAE, de-duplicated by parameters."""
    good = [r for r in state.evaluations if r["ok"] and _constraint(state, r) <= 0.0]
    uniq: dict[tuple, dict] = {}
    for r in good:
        uniq.setdefault(tuple(r["params"].values()), r)
    good = list(uniq.values())
    if not good:
        return []
    F = np.array([[r["objectives"]["itae"], r["objectives"]["ise"]] for r in good])
    idx = front_mod.non_dominated(F)
    pts = sorted((good[i] for i in idx), key=lambda r: (r["objectives"]["itae"], r["objectives"]["ise"]))
    return [{"params": p["params"], "objectives": p["objectives"], "rmse": p["rmse"],
             "generation": p["generation"]} for p in pts]


def write_outputs(state: TuneState, out: Path) -> dict:
    """front.json, front.csv, front.png and tune.json (the summary) from the state."""
    pts = front_points(state)
    front_mod.write_front(out, pts)
    F = np.array([[p["objectives"]["itae"], p["objectives"]["ise"]] for p in pts]).reshape(-1, 2)
    knee = front_mod.knee_index(F) if len(pts) else None
    allF = np.array([[r["objectives"]["itae"], r["objectives"]["ise"]] for r in state.evaluations
                     if r["ok"]]).reshape(-1, 2)
    ref = state.reference
    t2 = (ref["objectives"]["itae"], ref["objectives"]["ise"]) if ref and ref["ok"] else None
    cfg = state.config
    title = (f"NSGA-II pop {cfg.pop}, {state.gen_done} generations, {cfg.spec.case} wind {cfg.spec.wind}, "
             f"{cfg.spec.feedback}, seeds {list(cfg.spec.seeds)}{', robust' if cfg.spec.robust else ''}")
    front_mod.plot_front(out / "front.png", allF, F, knee, t2, title)
    beats = [i for i, p in enumerate(pts)
             if t2 and p["objectives"]["itae"] < t2[0] and p["objectives"]["ise"] < t2[1]]
    summary = {
        "algorithm": "nsga2", "pop": cfg.pop, "generations_done": state.gen_done, "generations": cfg.gen,
        "seed": cfg.seed, "constraint": cfg.constraint, "no_worse": cfg.no_worse,
        "variables": [asdict(v) for v in cfg.variables],
        "evaluation": {**asdict(cfg.spec), "seeds": list(cfg.spec.seeds)},
        "flights": state.flights, "evaluations": len(state.evaluations),
        "table2": ref, "front_size": len(pts), "knee": knee,
        "knee_point": pts[knee] if knee is not None else None,
        "front_beats_table2": beats,
    }
    front_mod._atomic(out / "tune.json", json.dumps(summary, indent=2) + "\n")
    return summary


def run_nsga2(cfg: TuneConfig, backend, out: Path, resume: bool = False, progress: bool = True) -> TuneState:
    """Run (or resume) to ``cfg.gen`` generations; outputs and checkpoint after each one.

    KeyboardInterrupt propagates after the last complete generation was saved.
    """
    if resume and (out / CHECKPOINT).exists():
        state = load(out)
        if not state.config.same_problem(cfg):
            raise ValueError(f"{out}: the checkpoint is of a different problem; use another --out")
        state.config = cfg
    else:
        state = new_state(cfg)
    if state.reference is None and cfg.table2 is not None:
        state.reference = _evaluate(state, np.array([cfg.table2]), backend, 0)[0]
        save(state, out)
    algo = state.algorithm
    bar = tqdm(total=cfg.gen, initial=min(state.gen_done, cfg.gen), desc="NSGA-II", unit="gen",
               disable=not progress)
    try:
        while state.gen_done < cfg.gen:
            pop = algo.ask()
            X = pop.get("X")
            recs = _evaluate(state, X, backend, state.gen_done + 1)
            F = np.array([[r["objectives"]["itae"], r["objectives"]["ise"]] for r in recs])
            G = np.array([[_constraint(state, r)] for r in recs])
            Evaluator().eval(StaticProblem(algo.problem, F=F, G=G), pop)
            algo.tell(infills=pop)
            state.evaluations.extend(recs)
            state.gen_done += 1
            save(state, out)
            summary = write_outputs(state, out)
            bar.update(1)
            if summary["knee_point"]:
                k = summary["knee_point"]["objectives"]
                bar.set_postfix(front=summary["front_size"], knee=f"{k['itae']:.3g}/{k['ise']:.3g}",
                                flights=state.flights)
    finally:
        bar.close()
    write_outputs(state, out)
    return state
