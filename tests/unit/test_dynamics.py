"""6-DOF dynamics: every term of design.md §3.3, the rigid body of §3.4, RK4, and the three backends."""

import dataclasses
import math

import numpy as np
import pytest

from autopilot.model.airframe import DEFAULT_AIRFRAME_PATH, Airframe
from autopilot.model.frames import quat_from_euler, quat_to_R
from autopilot.model.sim_config import load_sim_config
from sitl.dynamics import N_STATE, Dynamics
from sitl.ground import GroundParams
from sitl.plant import Plant
from sitl.sensors import make_sensors
from sitl.wind import NoWind

AF = Airframe.from_yaml()
GROUND = GroundParams.from_section(load_sim_config()["ground"])
NO_GROUND = dataclasses.replace(GROUND, enabled=False)
rng = np.random.default_rng(42)


def random_state(z=1.0):
    q = rng.normal(size=4)
    return np.r_[rng.normal(size=2), z, rng.normal(size=3), q / np.linalg.norm(q), rng.normal(size=3)]


def random_actuators(tail_sign=None):
    w2 = rng.uniform(-1, 1) * AF.omega_tail_max
    if tail_sign is not None:
        w2 = tail_sign * abs(w2)
    return np.array([rng.uniform(0, AF.omega_main_max), w2, rng.uniform(0, AF.omega_main_max),
                     rng.uniform(-1, 1) * AF.tilt_max, rng.uniform(-1, 1) * AF.tilt_max, 0.0, 0.0, 0.0])


def wrench(af, act, ground=NO_GROUND):
    """Body force F_B [N] and moment tau_B [N m] at rest (Omega = 0, level)."""
    dyn = Dynamics(af, ground, 1000.0, "reference")
    x = np.zeros(N_STATE)
    x[6] = 1.0
    x[2] = 10.0
    dx, sf = dyn.derivatives(x, act, np.zeros(3))
    return af.mass * sf, af.inertia @ dx[10:13]


@pytest.mark.parametrize("z", [1.0, -0.004])  # in the air; feet in contact
def test_numba_kernel_equals_python_and_numpy_reference_rhs(z):
    backends = {b: Dynamics(AF, GROUND, 1000.0, b) for b in ("numba", "python", "reference")}
    for _ in range(20):
        x, act, f = random_state(z), random_actuators(), rng.normal(size=3)
        ref_dx, ref_sf = backends["reference"].derivatives(x, act, f)
        for b in ("numba", "python"):
            dx, sf = backends[b].derivatives(x, act, f)
            assert np.allclose(dx, ref_dx, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref_dx)))
            assert np.allclose(sf, ref_sf, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref_sf)))


def test_numba_advance_equals_reference_advance_over_a_link_step():
    backends = {b: Dynamics(AF, GROUND, 1000.0, b) for b in ("numba", "python", "reference")}
    for z in (1.0, -0.002):
        x0, a0, tgt, f = random_state(z), random_actuators(), random_actuators(), rng.normal(size=3)
        out = {}
        for b, dyn in backends.items():
            x, a = x0.copy(), a0.copy()
            sf, acc = dyn.advance(x, a, tgt, f, 10)
            out[b] = (x, a, sf, acc)
        for b in ("numba", "python"):
            for got, ref in zip(out[b], out["reference"]):
                assert np.allclose(got, ref, rtol=1e-12, atol=1e-11)


def test_K_matches_plant_forces_and_moments_when_dropped_terms_vanish():
    af0 = dataclasses.replace(AF, dihedral=0.0)
    for _ in range(25):
        act = random_actuators(tail_sign=+1)  # K's tail reaction k_To2 u5 is unsigned only for u5 >= 0
        F, tau = wrench(af0, act)
        U = af0.U_from_actuators(act[0], act[1] * abs(act[1]), act[2], act[3], act[4])
        LMNXZ = af0.K @ U
        assert np.allclose([tau[0], tau[1], tau[2], F[0], F[2]], LMNXZ, rtol=1e-10, atol=1e-9)
        assert abs(F[1]) < 1e-12  # no side force without dihedral


def test_reaction_torque_pitch_term_is_about_minus_0_99_Nm_in_hover():
    w = math.sqrt(AF.mass * AF.gravity / (2 * AF.k_T_main * math.cos(AF.dihedral)))
    F, tau = wrench(AF, np.array([w, 0.0, w, 0.0, 0.0, 0.0, 0.0, 0.0]))
    assert tau[1] == pytest.approx(-0.99, abs=0.01)
    assert tau[1] == pytest.approx(-AF.k_To_main * math.sin(AF.dihedral) * 2 * w * w, rel=1e-12)
    assert F[2] == pytest.approx(AF.mass * AF.gravity, rel=1e-12)


def test_side_force_follows_dihedral_formula():
    for _ in range(10):
        act = random_actuators()
        F, _ = wrench(AF, act)
        Y = AF.k_T_main * math.sin(AF.dihedral) * (act[2] ** 2 * math.cos(act[4])
                                                   - act[0] ** 2 * math.cos(act[3]))
        assert F[1] == pytest.approx(Y, rel=1e-12, abs=1e-12)


def test_tail_thrust_reverses_but_its_reaction_torque_does_not():
    w2 = 20000.0
    Fp, tp = wrench(AF, np.array([0.0, w2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
    Fn, tn = wrench(AF, np.array([0.0, -w2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
    assert Fp[2] == pytest.approx(AF.k_T_tail * w2 * w2) and Fn[2] == pytest.approx(-Fp[2])
    assert tp[1] == pytest.approx(-AF.d * Fp[2]) and tn[1] == pytest.approx(-tp[1])
    assert tp[2] == pytest.approx(AF.k_To_tail * w2 * w2) and tn[2] == pytest.approx(tp[2])


def test_non_reversible_tail_clamps_negative_thrust():
    afn = dataclasses.replace(AF, tail_reversible=False)
    Fn, tn = wrench(afn, np.array([0.0, -20000.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
    assert Fn[2] == 0.0 and tn[1] == 0.0
    assert tn[2] == pytest.approx(AF.k_To_tail * 20000.0**2)
    Fp, _ = wrench(afn, np.array([0.0, 20000.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
    assert Fp[2] == pytest.approx(AF.k_T_tail * 20000.0**2)


def test_non_reversible_tail_from_the_yaml_clamps_in_every_backend(tmp_path):
    # the parameter as a user sets it (params/navig8.yaml tail_reversible: false), through the
    # plant, and the compiled kernel's clamp (not only the numpy reference) against the reference
    text = DEFAULT_AIRFRAME_PATH.read_text()
    assert "tail_reversible: {value: true" in text
    path = tmp_path / "navig8_fixed_pitch_tail.yaml"
    path.write_text(text.replace("tail_reversible: {value: true", "tail_reversible: {value: false"))
    afn = Airframe.from_yaml(path)
    assert afn.tail_reversible is False and AF.tail_reversible is True
    cfg = load_sim_config()
    plant = Plant(afn, cfg, NoWind(), make_sensors(cfg["sensors"], cfg["home"], 0))
    assert plant.dynamics.backend == "numba"
    x = np.zeros(N_STATE)
    x[6], x[2] = 1.0, 10.0
    pull = np.array([0.0, -20000.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    dx, sf = plant.dynamics.derivatives(x, pull, np.zeros(3))
    assert np.array_equal(sf, np.zeros(3)) and dx[5] == -AF.gravity          # no (negative) thrust
    assert np.allclose(AF.inertia @ dx[10:13], [0.0, 0.0, AF.k_To_tail * 20000.0**2], rtol=1e-12)
    rev = Plant(AF, cfg, NoWind(), make_sensors(cfg["sensors"], cfg["home"], 0))
    assert rev.dynamics.derivatives(x, pull, np.zeros(3))[0][5] < -AF.gravity  # the reversible tail pulls
    # the three backends agree with the clamp active (negative tail speeds, in the air and on the ground)
    backends = {b: Dynamics(afn, GROUND, 1000.0, b) for b in ("numba", "python", "reference")}
    for z in (1.0, -0.004):
        for _ in range(10):
            xs, act, f = random_state(z), random_actuators(tail_sign=-1), rng.normal(size=3)
            ref_dx, ref_sf = backends["reference"].derivatives(xs, act, f)
            for b in ("numba", "python"):
                got_dx, got_sf = backends[b].derivatives(xs, act, f)
                assert np.allclose(got_dx, ref_dx, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref_dx)))
                assert np.allclose(got_sf, ref_sf, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref_sf)))


def test_torque_free_spin_with_Ixz_conserves_world_angular_momentum_and_energy():
    assert AF.Ixz != 0.0
    dyn = Dynamics(AF, NO_GROUND, 1000.0, "numba")
    x = np.zeros(N_STATE)
    x[6:10] = quat_from_euler(0.3, -0.2, 1.0)
    x[10:13] = [2.0, -3.0, 4.0]
    act = np.zeros(8)
    I = AF.inertia

    def invariants():
        om = x[10:13]
        return quat_to_R(x[6:10]) @ (I @ om), 0.5 * om @ I @ om

    H0, E0 = invariants()
    for _ in range(300):  # 3 s
        dyn.advance(x, act, np.zeros(8), np.zeros(3), 10)
    H, E = invariants()
    assert np.linalg.norm(H - H0) / np.linalg.norm(H0) < 1e-8
    assert abs(E - E0) / E0 < 1e-8
    assert abs(np.linalg.norm(x[6:10]) - 1.0) < 1e-14
    assert np.linalg.norm(x[10:13] - [2.0, -3.0, 4.0]) > 0.1  # it really tumbled (Ixz couples the axes)


def test_free_fall_follows_z0_minus_half_g_t_squared_with_zero_specific_force():
    dyn = Dynamics(AF, GROUND, 1000.0, "numba")
    x = np.zeros(N_STATE)
    x[6], x[2] = 1.0, 20.0
    act = np.zeros(8)
    for k in range(1, 101):
        sf, acc = dyn.advance(x, act, np.zeros(8), np.zeros(3), 10)
        t = 0.01 * k
        assert x[2] == pytest.approx(20.0 - 0.5 * AF.gravity * t * t, abs=1e-12)
    assert np.allclose(sf, 0.0, atol=1e-15)
    assert np.allclose(acc, [0.0, 0.0, -AF.gravity], atol=1e-15)


def test_rk4_at_1kHz_matches_a_10x_finer_rk4_on_a_manoeuvre():
    coarse, fine = Dynamics(AF, NO_GROUND, 1000.0, "numba"), Dynamics(AF, NO_GROUND, 10000.0, "numba")
    x0 = np.zeros(N_STATE)
    x0[6], x0[2] = 1.0, 5.0
    a0 = np.array([4800.0, 12000.0, 4700.0, 0.1, -0.1, 0.0, 0.0, 0.0])
    xs = {}
    for name, dyn, n in (("coarse", coarse, 10), ("fine", fine, 100)):
        x, a = x0.copy(), a0.copy()
        for k in range(100):  # 1 s of varying commands
            tgt = np.array([4800 + 300 * math.sin(k / 7), 12000 * math.cos(k / 5), 4700.0,
                            0.3 * math.sin(k / 9), 0.0, 0.0, 0.0, 0.0])
            dyn.advance(x, a, tgt, np.zeros(3), n)
        xs[name] = x
    # measured 2e-8: the stages see the exact actuator trajectory, so RK4 keeps its order
    assert np.max(np.abs(xs["coarse"][0:3] - xs["fine"][0:3])) < 1e-6
    assert np.max(np.abs(xs["coarse"][10:13] - xs["fine"][10:13])) < 1e-5


def test_unknown_backend_is_rejected():
    with pytest.raises(ValueError):
        Dynamics(AF, GROUND, 1000.0, "euler")


def test_the_accelerometer_is_the_steps_mean_specific_force_so_a_touchdown_integrates_exactly():
    # a level drop onto the ground at 0.5 m/s, rotors off: the contact spike lasts milliseconds.
    # The mean specific force over each 10 ms step integrates to the step's velocity change (the
    # vehicle stays level, so body z is world z); an end-of-step sample does not (it aliases).
    dyn = Dynamics(AF, GROUND, 1000.0, "numba")
    x = np.zeros(N_STATE)
    x[6], x[2], x[5] = 1.0, 0.02, -0.5
    act = np.zeros(8)
    T = 0.01
    worst_mean, worst_point = 0.0, 0.0
    for _ in range(30):
        vz0 = x[5]
        sf, _ = dyn.advance(x, act, np.zeros(8), np.zeros(3), 10)
        point = dyn.derivatives(x, act, np.zeros(3))[1]
        dv = x[5] - vz0
        worst_mean = max(worst_mean, abs((sf[2] - AF.gravity) * T - dv))
        worst_point = max(worst_point, abs((point[2] - AF.gravity) * T - dv))
    assert abs(x[5]) < 0.05 and x[2] > -0.01  # came to rest on the feet
    assert worst_mean < 1e-4 * 0.5  # RK4's own quadrature of the contact force
    assert worst_point > 0.05  # the point sample misses most of the impulse in some step
