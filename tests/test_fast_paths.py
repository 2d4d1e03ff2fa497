"""The performance fast paths give exactly what the paths they replace give (issue 3/4 benchmarks)."""

from __future__ import annotations

import numpy as np

from autopilot.control.filters import LowPass2
from autopilot.mavlink.messages import MessageRegistry
from autopilot.mavlink.service import Outbox


def test_filter_update_lists_matches_update_derivative_and_midpoint_bit_for_bit():
    rng = np.random.default_rng(3)
    a, b = LowPass2(20.0, 0.01, 12), LowPass2(20.0, 0.01, 12)
    x0 = rng.normal(size=12)
    a.reset(x0)
    b.reset(x0)
    for _ in range(50):
        x = rng.normal(size=12)
        y = a.update(x)
        yl, ypl = b.update_lists(x.tolist())
        assert yl == y.tolist()
        inv = 1.0 / 0.01
        assert [(u - v) * inv for u, v in zip(yl, ypl)] == a.derivative().tolist()
        assert [0.5 * (u + v) for u, v in zip(yl, ypl)] == a.midpoint().tolist()


def test_ekf_status_reports_the_values_of_health():
    from autopilot import frames
    from autopilot.airframe import Airframe
    from autopilot.core import FlightCore
    from autopilot.params import ParamStore
    from sitl.config import load_sim_config
    from sitl.plant import Plant

    af = Airframe.from_yaml()
    sim = load_sim_config()
    plant = Plant.from_sim(af, sim, "none", 2)
    trim = plant.hover_trim()
    plant.reset(plant.hover_trim_state((0.0, 0.0, 5.0)))
    mag_W = frames.w_from_ned(np.asarray(sim["sensors"]["mag_field_ned"], dtype=float))
    core = FlightCore(af, ParamStore.load(persist=False), mag_W, 0.01)
    core.reset(trim.command, trim.actuators)
    frame = plant.frame()
    for _ in range(300):
        out = core.step(frame, None, armed=True)
        frame = plant.step(out.cmd)
        if core.aligned:
            s, h = core.ekf.status(), core.ekf.health()
            assert (s.diverged, s.starved, s.starved_imu, s.starved_fix, s.reason) == (
                h.diverged, h.starved, h.starved_imu, h.starved_fix, h.diverged_reason)
            assert np.array_equal(s.cov_diag, h.cov_diag)
            np.testing.assert_equal(s.fix_ratio, h.fix.test_ratio)
            np.testing.assert_equal(s.mag_ratio, h.mag.test_ratio)
            assert core.estimator_ok == (not (h.diverged or h.starved))
    assert core.aligned


def test_registry_rate_cache_follows_invalidation():
    rate = {"hz": 10.0}
    outbox = Outbox()
    reg = MessageRegistry(outbox)
    reg.register_stream(30, lambda now: [now], lambda: rate["hz"])
    reg.use_rate_cache(True)
    assert reg.interval_us(30) == 100_000
    rate["hz"] = 50.0
    assert reg.interval_us(30) == 100_000      # cached until told
    reg.invalidate_rates()
    assert reg.interval_us(30) == 20_000
    assert reg.set_interval(30, 5_000) == 0     # an explicit interval still wins
    assert reg.interval_us(30) == 5_000
    for t in range(0, 20_001, 1_000):
        reg.tick(t)
    sent = [m for _, m in outbox.drain()]
    assert sent == list(range(0, 20_001, 5_000))
