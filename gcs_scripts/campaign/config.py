"""A campaign's configuration and its deterministic sampling into flight jobs (design.md §7.4).

The YAML (example: ``params/campaigns/margins.yaml``)::

    seed: 2026                 # campaign seed: run i is sampled from default_rng([seed, i])
    case: paper                # the flown case, its path time, feedback, parameter file
    duration: 150
    feedback: ekf
    params: null               # a values file (relative: to the working directory)
    mode: joint                # joint: every distribution sampled on every run;
                               # one-at-a-time: each run perturbs one (uniformly picked) entry
    seeds: [1, 1000000]        # the flight seed, uniform integer in [lo, hi]
    wind: {paper: 1.0}         # wind model: weights of a choice (normalised)
    plant:                     # plant perturbations (plant-only; the autopilot's model stays nominal)
      mass: {factor: {uniform: [0.8, 1.8]}}
    sim:                       # sim YAML entries (section.key), a factor of the file's value or a value
      sensors.fix_latency: {value: {uniform: [0.0, 0.03]}}
    faults:                    # optional: one injected failure per run (design.md §3.9)
      specs: [motor:2=stuck, mag=garbage, vio=off]   # UNIT[:INSTANCE]=TYPE, one picked uniformly
      time: {uniform: [20, 120]}                     # its start on the path's clock [s]
    nominal: {seeds: [1, 2, 3, 4, 5], wind: paper}   # optional: the nominal plant, scored alike
    within: 2.0                # the "within N x nominal" ratio of the report
    worst: 5                   # worst cases listed

A distribution is ``{uniform: [lo, hi]}``, ``{loguniform: [lo, hi]}``, ``{normal: [mean, sd]}``
(optionally with ``clip: [lo, hi]``) or ``{choice: [v1, v2, ...]}``. A plant entry with
``factor`` becomes ``NAME=xF``, with ``value`` ``NAME=V``; a sim entry with ``factor`` becomes
``section.key=F*base`` (base: the sim YAML's value); a sim name may list several keys
("sensors.gyro_noise,sensors.accel_noise": one draw scales them all). ``wind: MODEL`` in an
entry flies the runs that sample it in that wind model. Floats are written by repr, so the
reproducing command flies the sampled values exactly. Sampling order per run: seed, wind, then
the plant and sim entries in file order (one-at-a-time: the pick first), then the failure
(its spec, its time), so run i does not depend on how many runs there are, and a campaign
without ``faults`` samples as before.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot.model.airframe import ConfigError, load_yaml_file
from autopilot.model.sim_config import DEFAULT_SIM_PATH, load_sim_config
from gcs_scripts.batch.jobs import FlightJob

__all__ = ["Campaign", "load_campaign", "sample_run", "nominal_jobs"]

_KEYS = {"seed", "case", "duration", "feedback", "params", "mode", "seeds", "wind", "plant", "sim", "nominal",
         "within", "worst", "faults"}
_DISTS = {"uniform", "loguniform", "normal", "choice"}


@dataclass(frozen=True)
class Entry:
    """One perturbed quantity: plant NAME or sim section.key, as a factor or a value."""

    kind: str        # "plant" | "sim"
    name: str
    how: str         # "factor" | "value"
    dist: str
    args: tuple
    clip: tuple[float, float] | None
    base: tuple[float, ...] = ()   # sim: the sim YAML's value of each key
    wind: str | None = None        # the wind model this entry flies in (overrides the drawn one)


@dataclass(frozen=True)
class Campaign:
    path: str
    seed: int
    case: str
    duration_s: float | None
    feedback: str
    params: str | None
    mode: str
    seed_range: tuple[int, int]
    winds: tuple[tuple[str, float], ...]
    entries: tuple[Entry, ...]
    nominal_seeds: tuple[int, ...]
    nominal_wind: str
    within: float
    worst: int
    fault_specs: tuple[str, ...] = ()       # UNIT[:INSTANCE]=TYPE, one picked per run
    fault_time: Entry | None = None         # the distribution of its start [s]


def _faults(raw, where: str) -> tuple[tuple[str, ...], Entry | None]:
    """The ``faults`` section: its specs checked (sitl.faults' rules) and its time distribution."""
    if raw is None:
        return (), None
    from sitl.faults import parse_fault

    if not isinstance(raw, dict) or set(raw) != {"specs", "time"} or not raw["specs"]:
        raise ConfigError(f"{where}: faults needs specs: [UNIT[:INSTANCE]=TYPE, ...] and time: "
                          "a distribution")
    specs = tuple(str(x) for x in raw["specs"])
    for spec in specs:
        try:
            parse_fault(f"{spec}@0")
        except ConfigError as exc:
            raise ConfigError(f"{where}: faults: {exc}") from None
    t = _entry("faults", "time", {"value": raw["time"]}, {}, where)
    return specs, t


def _entry(kind: str, name: str, spec, sim_base: dict, where: str) -> Entry:
    spec = dict(spec) if isinstance(spec, dict) else {}
    wind = spec.pop("wind", None)
    if len(spec) != 1 or next(iter(spec)) not in ("factor", "value"):
        raise ConfigError(f"{where}: {kind}.{name} needs one of factor: or value: (and optionally wind:)")
    how, dist = next(iter(spec.items()))
    if not isinstance(dist, dict):
        raise ConfigError(f"{where}: {kind}.{name}.{how} must be a distribution mapping")
    clip = dist.get("clip")
    names = set(dist) - {"clip"}
    if len(names) != 1 or not names <= _DISTS:
        raise ConfigError(f"{where}: {kind}.{name}: one distribution of {sorted(_DISTS)} expected, "
                          f"got {dist}")
    d = names.pop()
    args = tuple(dist[d])
    if d != "choice" and (len(args) != 2 or not all(isinstance(a, int | float) for a in args)):
        raise ConfigError(f"{where}: {kind}.{name}: {d} needs two numbers")
    if d in ("uniform", "loguniform") and not args[0] <= args[1]:
        raise ConfigError(f"{where}: {kind}.{name}: {d} needs lo <= hi")
    if d == "loguniform" and args[0] <= 0:
        raise ConfigError(f"{where}: {kind}.{name}: loguniform needs lo > 0")
    base = []
    if kind == "sim":
        for item in name.split(","):
            section, dot, key = item.strip().partition(".")
            if not dot or section not in sim_base or key not in sim_base[section]:
                raise ConfigError(f"{where}: sim.{item}: no such entry in the sim YAML")
            base.append(float(sim_base[section][key]))
    return Entry(kind, name, how, d, args, tuple(clip) if clip else None, tuple(base), wind)


def load_campaign(path: str | Path, sim_path=DEFAULT_SIM_PATH) -> Campaign:
    """Read and check a campaign YAML (unknown keys and malformed distributions: ConfigError)."""
    raw = load_yaml_file(path)
    where = str(path)
    unknown = set(raw) - _KEYS
    if unknown:
        raise ConfigError(f"{where}: unknown keys {sorted(unknown)} (known: {sorted(_KEYS)})")
    mode = raw.get("mode", "joint")
    if mode not in ("joint", "one-at-a-time"):
        raise ConfigError(f"{where}: mode must be joint or one-at-a-time, got {mode!r}")
    sim_base = load_sim_config(sim_path)
    entries = [_entry("plant", n, s, sim_base, where) for n, s in (raw.get("plant") or {}).items()]
    entries += [_entry("sim", n, s, sim_base, where) for n, s in (raw.get("sim") or {}).items()]
    fault_specs, fault_time = _faults(raw.get("faults"), where)
    if mode == "one-at-a-time" and not entries:
        raise ConfigError(f"{where}: one-at-a-time needs plant or sim entries")
    wind = raw.get("wind", {"paper": 1.0})
    if isinstance(wind, str):
        wind = {wind: 1.0}
    total = float(sum(wind.values()))
    if total <= 0:
        raise ConfigError(f"{where}: wind weights must sum to > 0")
    seeds = raw.get("seeds", [1, 1_000_000])
    nominal = raw.get("nominal") or {}
    return Campaign(path=where, seed=int(raw.get("seed", 1)), case=str(raw.get("case", "paper")),
                    duration_s=None if raw.get("duration") is None else float(raw["duration"]),
                    feedback=str(raw.get("feedback", "ekf")), mode=mode,
                    params=str(Path(raw["params"]).resolve()) if raw.get("params") else None,
                    seed_range=(int(seeds[0]), int(seeds[1])),
                    winds=tuple((str(k), float(v) / total) for k, v in wind.items()),
                    entries=tuple(entries), nominal_seeds=tuple(int(s) for s in nominal.get("seeds", ())),
                    nominal_wind=str(nominal.get("wind", "paper")), within=float(raw.get("within", 2.0)),
                    worst=int(raw.get("worst", 5)), fault_specs=fault_specs, fault_time=fault_time)


def _draw(e: Entry, rng: np.random.Generator) -> float:
    if e.dist == "uniform":
        v = rng.uniform(e.args[0], e.args[1])
    elif e.dist == "loguniform":
        v = float(np.exp(rng.uniform(np.log(e.args[0]), np.log(e.args[1]))))
    elif e.dist == "normal":
        v = rng.normal(e.args[0], e.args[1])
    else:
        v = e.args[int(rng.integers(len(e.args)))]
    v = float(v)
    if e.clip:
        v = min(max(v, e.clip[0]), e.clip[1])
    return v


def _specs(e: Entry, v: float) -> list[str]:
    if e.kind == "plant":
        return [f"{e.name}=x{v!r}" if e.how == "factor" else f"{e.name}={v!r}"]
    keys = [k.strip() for k in e.name.split(",")]
    return [f"{k}={float(v * b if e.how == 'factor' else v)!r}" for k, b in zip(keys, e.base)]


def sample_run(c: Campaign, i: int) -> tuple[FlightJob, dict]:
    """Run ``i``'s job and its sampled values ({entry: factor or value})."""
    rng = np.random.default_rng([c.seed, i])
    seed = int(rng.integers(c.seed_range[0], c.seed_range[1] + 1))
    names = [w for w, _ in c.winds]
    wind = names[int(rng.choice(len(names), p=[p for _, p in c.winds]))]
    chosen = c.entries
    if c.mode == "one-at-a-time":
        chosen = (c.entries[int(rng.integers(len(c.entries)))],)
    plant, sim, sampled = [], [], {}
    for e in chosen:
        v = _draw(e, rng)
        sampled[f"{e.kind}.{e.name}"] = {e.how: v}
        (plant if e.kind == "plant" else sim).extend(_specs(e, v))
        wind = e.wind or wind
    faults: tuple[str, ...] = ()
    if c.fault_specs:
        pick = c.fault_specs[int(rng.integers(len(c.fault_specs)))]
        t = max(0.0, _draw(c.fault_time, rng))
        faults = (f"{pick}@{t!r}",)
        sampled["fault"] = {"spec": pick, "t_s": t}
    job = FlightJob(case=c.case, wind=wind, feedback=c.feedback, seed=seed, duration_s=c.duration_s,
                    params_path=c.params, plant=tuple(plant), sim=tuple(sim), faults=faults, tag=f"run {i}")
    return job, sampled


def nominal_jobs(c: Campaign) -> list[FlightJob]:
    """The nominal plant on the nominal seeds (the reference of "within N x nominal")."""
    return [FlightJob(case=c.case, wind=c.nominal_wind, feedback=c.feedback, seed=s, duration_s=c.duration_s,
                      params_path=c.params, tag=f"nominal {s}") for s in c.nominal_seeds]
