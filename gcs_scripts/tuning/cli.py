"""``navig8 tune``: the command line of the NSGA-II tuner (design.md §7.2).

    navig8 tune --algorithm nsga2 --pop N --gen G --duration S --workers W [--dask local|tcp://...]
                --out DIR [--var NAME[=LO:HI]]... [--seeds K] [--robust] [--constraint] [--no-worse]
                [--feedback ekf|truth] [--params FILE] [--resume] [--apply FILE|udp:HOST:PORT]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from autopilot.model.airframe import ConfigError
from autopilot.navigation.trajectory import CASES
from autopilot.params.store import DEFAULT_VALUES_PATH, ParamError, ParamStore
from gcs_scripts.batch.executor import make_backend
from gcs_scripts.tuning.apply import apply_point, pick
from gcs_scripts.tuning.evaluate import EvalSpec, f32
from gcs_scripts.tuning.nsga import TuneConfig, front_points, run_nsga2
from gcs_scripts.tuning.variables import TABLE2, parse_variables
from sitl.wind import WIND_MODELS

__all__ = ["add_parser", "add_backend_args", "config_from_args", "run"]


def add_backend_args(p: argparse.ArgumentParser) -> None:
    """``--workers`` and ``--dask``, shared by tune and campaign."""
    p.add_argument("--workers", type=int, default=None, metavar="W",
                   help="worker processes (default: the machine's cores)")
    p.add_argument("--dask", default=None, metavar="local|tcp://HOST:PORT",
                   help="run on Dask: 'local' starts a LocalCluster of --workers processes, an address "
                        "uses a running scheduler (default: the local process pool)")


def add_parser(sub) -> None:
    p = sub.add_parser("tune", help="NSGA-II gain tuning on ITAE and ISE over in-process flights")
    p.add_argument("--algorithm", choices=("nsga2",), default="nsga2")
    p.add_argument("--pop", type=int, default=16, metavar="N", help="population size (default 16)")
    p.add_argument("--gen", type=int, default=10, metavar="G",
                   help="generations, the initial population included (default 10)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="path time of each flight [s] (default: the case's, 150 s for paper)")
    p.add_argument("--case", choices=CASES, default="paper")
    p.add_argument("--wind", choices=WIND_MODELS, default="paper", help="wind model (default paper)")
    p.add_argument("--feedback", choices=("ekf", "truth"), default="ekf")
    p.add_argument("--seeds", type=int, default=1, metavar="K",
                   help="fly each individual on seeds 1..K and average (default 1)")
    p.add_argument("--robust", action="store_true",
                   help="also fly each seed on the perturbed plants of design.md §7.2 and average")
    p.add_argument("--constraint", action="store_true",
                   help="feasible only without allocation saturation (and always: without failure)")
    p.add_argument("--no-worse", action="store_true",
                   help="feasible only if no axis' RMSE is above Table 2's gains' on the same flights")
    p.add_argument("--var", action="append", default=[], metavar="NAME[=LO:HI]",
                   help="a decision variable (repeatable; default: Table 2's outer-loop gains)")
    p.add_argument("--params", type=Path, default=None, metavar="FILE",
                   help="parameter values YAML every flight starts from (default the autopilot's)")
    p.add_argument("--seed", type=int, default=1, help="seed of the algorithm (default 1)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR")
    p.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.pkl")
    p.add_argument("--apply", default=None, metavar="FILE|udp:HOST:PORT",
                   help="write the picked point as a --params YAML, or PARAM_SET it on a running autopilot")
    p.add_argument("--pick", default="knee", metavar="knee|itae|ise|INDEX",
                   help="which front point --apply uses (default knee)")
    p.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    add_backend_args(p)


def config_from_args(a) -> TuneConfig:
    """The TuneConfig of parsed ``navig8 tune`` arguments."""
    store = ParamStore.load(values_path=a.params or DEFAULT_VALUES_PATH, persist=False)
    variables = tuple(parse_variables(a.var, store))
    names = tuple(v.name for v in variables)
    current = tuple(f32(store.get(n)) for n in names)
    table2 = tuple(f32(TABLE2.get(n, store.get(n))) for n in names)
    if a.pop < 2 or a.gen < 1 or a.seeds < 1:
        raise ValueError("need --pop >= 2, --gen >= 1, --seeds >= 1")
    spec = EvalSpec(names=names, case=a.case, wind=a.wind, feedback=a.feedback,
                    seeds=tuple(range(1, a.seeds + 1)), duration_s=a.duration,
                    params_path=str(a.params) if a.params else None, robust=a.robust)
    return TuneConfig(variables=variables, spec=spec, pop=a.pop, gen=a.gen, seed=a.seed,
                      constraint=a.constraint, no_worse=a.no_worse, current=current, table2=table2)


def run(a) -> int:
    try:
        cfg = config_from_args(a)
    except (ValueError, ConfigError, ParamError) as exc:
        print(f"navig8 tune: {exc}", file=sys.stderr)
        return 2
    try:
        with make_backend(a.workers, a.dask) as backend:
            state = run_nsga2(cfg, backend, a.out, resume=a.resume, progress=not a.no_progress)
    except KeyboardInterrupt:
        print(f"navig8 tune: interrupted; the result of the last complete generation is in {a.out}/ "
              f"(continue with --resume)", file=sys.stderr)
        return 130
    except ValueError as exc:
        print(f"navig8 tune: {exc}", file=sys.stderr)
        return 2
    summary = json.loads((a.out / "tune.json").read_text())
    pts = front_points(state)
    print(f"navig8 tune: {state.gen_done} generations, {state.flights} flights; front of {len(pts)} points "
          f"in {a.out}/front.json, front.csv, front.png")
    ref = summary["table2"]
    if ref and ref["ok"]:
        o = ref["objectives"]
        print(f"  Table 2 gains: ITAE {o['itae']:.6g} s^2, ISE {o['ise']:.6g} s; "
              f"front points better in both: {len(summary['front_beats_table2'])}")
    if a.apply:
        try:
            apply_point(pick(pts, summary["knee"], a.pick), a.apply, str(a.params) if a.params else None)
        except Exception as exc:  # noqa: BLE001 - one line, exit 1 (no vehicle, rejected echo, bad path)
            print(f"navig8 tune: --apply: {type(exc).__name__}: {exc}", file=sys.stderr)
            return 1
    return 0
