"""The execution layer, the tuner and the campaign on real worker processes, pool and Dask
(design.md §7.2-§7.4): tiny problems, 5 s flights.

- NSGA-II, population 4, 2 generations: the ``navig8 tune`` command on a running Dask cluster
  (``--dask tcp://...``) writes the front; the same run on the pool, interrupted (Ctrl-C)
  during generation 2 and resumed on Dask, ends with the identical front;
- a 4-flight campaign gives the identical campaign.json on the pool and on Dask;
- ``--apply udp:...`` sets the gains on a running autopilot, echo checked;
- a job that raises is retried once and then recorded failed, and the rest of the batch is
  unaffected; a job that kills its worker is retried and the jobs beside it succeed; a job that
  kills its worker every time runs exactly twice, Dask's own re-runs being off; all on both
  backends (the last two come last: they kill workers).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from gcs_scripts.batch.executor import DASK_CONFIG, DaskBackend, PoolBackend
from gcs_scripts.campaign.cli import run_campaign
from gcs_scripts.navig8 import _parser
from gcs_scripts.navig8 import main as navig8
from gcs_scripts.tuning.cli import config_from_args
from gcs_scripts.tuning.nsga import run_nsga2

pytestmark = pytest.mark.e2e

TESTS = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def backends():
    """A 2-process pool and a 2-worker Dask LocalCluster, shared by the tests of this module."""
    path = os.environ.get("PYTHONPATH", "")
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(TESTS), path) if p)  # batch_helpers
    import sys
    sys.path.insert(0, str(TESTS))
    pool, dask = PoolBackend(2), DaskBackend("local", 2)
    try:
        yield {"pool": pool, "dask": dask}
    finally:
        pool.close()
        dask.close()
        os.environ["PYTHONPATH"] = path


class _InterruptAt:
    """The real backend, interrupted (as by Ctrl-C) when its ``n``-th batch starts."""

    def __init__(self, backend, n):
        self.backend, self.n, self.calls = backend, n, 0

    def run(self, fn, jobs, on_done=None):
        self.calls += 1
        if self.calls == self.n:
            raise KeyboardInterrupt
        return self.backend.run(fn, jobs, on_done)


def test_nsga2_pop4_gen2_front_on_dask_equals_the_run_interrupted_on_the_pool_and_resumed(backends, tmp_path):
    args = ["tune", "--algorithm", "nsga2", "--pop", "4", "--gen", "2", "--duration", "5", "--no-progress"]
    full = tmp_path / "full"
    address = backends["dask"].client.scheduler.address          # the command on a running cluster
    assert address.startswith("tcp://")
    assert navig8([*args, "--dask", address, "--out", str(full)]) == 0
    front = json.loads((full / "front.json").read_text())
    assert front and all(set(p["objectives"]) == {"itae", "ise"} and len(p["params"]) == 14 for p in front)
    assert (full / "front.png").stat().st_size > 0 and (full / "front.csv").exists()
    summary = json.loads((full / "tune.json").read_text())
    assert summary["generations_done"] == 2 and summary["flights"] == 4 + 1 + 4   # + Table 2's point

    cut = tmp_path / "cut"
    cfg = config_from_args(_parser().parse_args([*args, "--out", str(cut)]))
    with pytest.raises(KeyboardInterrupt):
        run_nsga2(cfg, _InterruptAt(backends["pool"], 3), cut, progress=False)   # Table 2, gen 1, (gen 2)
    partial = json.loads((cut / "tune.json").read_text())
    assert partial["generations_done"] == 1 and json.loads((cut / "front.json").read_text())
    run_nsga2(cfg, backends["dask"], cut, resume=True, progress=False)
    assert (cut / "front.json").read_text() == (full / "front.json").read_text()


def test_a_4_flight_campaign_is_identical_on_the_pool_and_on_dask(backends, tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("seed: 11\ncase: paper\nduration: 5\nmode: joint\nwind: {paper: 0.5, dryden: 0.5}\n"
                   "plant:\n  mass: {factor: {uniform: [0.9, 1.2]}}\n"
                   "sim:\n  sensors.fix_latency: {value: {uniform: [0.0, 0.02]}}\n"
                   "nominal: {seeds: [1]}\n")
    a = run_campaign(cfg, 4, backends["pool"], progress=False)
    b = run_campaign(cfg, 4, backends["dask"], progress=False)
    assert json.dumps(a) == json.dumps(b)
    assert a["runs"] == 4 and set(a["rmse_percentiles"]) == {"x", "y", "z", "theta", "psi"}
    assert a["failures"]["total"] == 0 and a["flown"] == 4
    assert all(f["plant"][0].startswith("mass=x") for f in a["flights"])


def test_apply_pushes_the_picked_gains_to_a_running_autopilot_with_the_echo_checked(tmp_path):
    from gcs_scripts.client.vehicle import connect
    from gcs_scripts.flight.launch import SitlPair
    from gcs_scripts.tuning.apply import apply_point

    point = {"params": {"NI_POS_X_P": 4.25, "NI_ATT_P_D": 14.5}, "objectives": {"itae": 1.0, "ise": 2.0}}
    lines = []
    with SitlPair(params_values={}, seed=1) as pair:
        apply_point(point, pair.api_connect, None, timeout_s=20, progress=lines.append)
        v = connect(pair.api_connect, timeout_s=20, progress=None)
        try:
            assert v.get_param("NI_POS_X_P", timeout_s=10) == pytest.approx(4.25)
            assert v.get_param("NI_ATT_P_D", timeout_s=10) == pytest.approx(14.5)
        finally:
            v.close()
    assert len(lines) == 2 and all("echoed" in ln for ln in lines)


def _worker_settings(dask_backend):
    import dask

    keys = list(DASK_CONFIG)
    return dask_backend.client.run(lambda: [dask.config.get(k) for k in keys])


def test_every_local_cluster_worker_runs_with_the_flight_settings(backends):
    """The LocalCluster's workers carry DASK_CONFIG (no profiler, slow ticks and monitors),
    and its scheduler re-runs no task whose worker died."""
    got = _worker_settings(backends["dask"])
    assert len(got) == 2 and all(v == list(DASK_CONFIG.values()) for v in got.values())
    client = backends["dask"].client
    assert client.run_on_scheduler(lambda dask_scheduler: dask_scheduler.allowed_failures) == 0


@pytest.mark.parametrize("name", ["pool", "dask"])
def test_a_raising_job_is_retried_once_then_failed_and_the_batch_goes_on(backends, name, tmp_path):
    import batch_helpers as h

    jobs = [("square", 3), ("raise_always", 1), ("raise_once", str(tmp_path / "a")), ("square", 7)]
    res = backends[name].run(h.dispatch, jobs)
    assert [r.index for r in res] == list(range(4))               # job order, not arrival
    assert res[0].value == 9 and res[3].value == 49 and res[0].ok and res[3].ok
    assert res[0].attempts == res[3].attempts == 1
    assert not res[1].ok and res[1].value is None and res[1].attempts == 2
    assert res[1].error == "RuntimeError: job 1 always fails"
    assert res[2].ok and res[2].attempts == 2 and res[2].value == "second attempt ok"


@pytest.mark.parametrize("name", ["pool", "dask"])
def test_a_killed_worker_is_retried_and_the_jobs_beside_it_still_succeed(backends, name, tmp_path):
    """A job on a worker that dies counts one attempt, the killer's and any other job's then
    in flight (design.md §7.3): which others were in flight is up to the scheduling, so the
    jobs beside the killer are asserted to succeed (one death costs at most one of their two
    attempts), not their attempt counts. Kept apart from the raising jobs of the test above,
    whose attempt counts are exact only without a death beside them."""
    import batch_helpers as h

    jobs = [("square", 3), ("exit_worker_once", str(tmp_path / "b")), ("square", 7), ("square", 8)]
    res = backends[name].run(h.dispatch, jobs)
    assert [r.index for r in res] == list(range(4))
    assert [r.value for r in res] == [9, "survived", 49, 64] and all(r.ok for r in res)
    assert res[1].attempts == 2
    if name == "dask":  # the nanny restarted the killed worker with the same settings
        got = _worker_settings(backends["dask"])
        assert all(v == list(DASK_CONFIG.values()) for v in got.values())


@pytest.mark.parametrize("name", ["pool", "dask"])
def test_a_job_that_kills_its_worker_every_time_runs_exactly_twice_then_is_recorded_failed(
        backends, name, tmp_path):
    import batch_helpers as h

    counter = tmp_path / "runs"
    res = backends[name].run(h.dispatch, [("exit_worker_always", str(counter))])
    assert not res[0].ok and res[0].attempts == 2
    assert counter.read_text().splitlines() == ["run", "run"]         # no unseen re-run
    again = backends[name].run(h.dispatch, [("square", 5)])            # the backend still works
    assert again[0].ok and again[0].value == 25

