"""Full-plant trim (sitl.trim): an equilibrium of every term, asymmetric as design.md §3.3/§4.6 says."""

import dataclasses
import math

import numpy as np
import pytest

from autopilot.model.airframe import Airframe
from autopilot.model.sim_config import load_sim_config
from sitl.actuators import ActuatorParams, command_targets, state_to_array
from sitl.dynamics import Dynamics
from sitl.ground import GroundParams
from sitl.trim import TrimError, solve_trim, trim_residual

AF = Airframe.from_yaml()
NO_GROUND = dataclasses.replace(GroundParams.from_section(load_sim_config()["ground"]), enabled=False)


@pytest.mark.parametrize("theta, psi", [(0.0, 0.0), (0.3, 0.5), (-0.3, -1.0), (1.45, 0.0)])
def test_trim_is_an_equilibrium_of_the_full_plant(theta, psi):
    tr = solve_trim(AF, theta, psi)
    act = state_to_array(tr.actuators)
    for backend in ("numba", "reference"):
        r = trim_residual(Dynamics(AF, NO_GROUND, 1000.0, backend), act, tr.phi, theta, psi)
        assert np.max(np.abs(r)) < 1e-9


def test_hover_trim_is_asymmetric_and_the_tail_carries_the_reaction_torque_pitch():
    tr = solve_trim(AF, 0.0)
    a = tr.actuators
    tail_N = AF.k_T_tail * a.omega2 * abs(a.omega2)
    assert 1.5 < tail_N < 2.0  # design.md §4.6: about 1.75 N just to hover with gamma = 10 deg
    assert abs(a.omega1 - a.omega3) > 1.0 and abs(tr.phi) > 1e-5
    assert 4700 < a.omega1 < 4900 and 4700 < a.omega3 < 4900


def test_trim_without_dihedral_is_symmetric_and_needs_no_tail():
    tr = solve_trim(dataclasses.replace(AF, dihedral=0.0), 0.0)
    a = tr.actuators
    assert a.omega1 == pytest.approx(a.omega3, rel=1e-12)
    assert abs(AF.k_T_tail * a.omega2 * abs(a.omega2)) < 1e-9 and abs(tr.phi) < 1e-12


def test_trim_command_maps_back_to_the_trim_actuators():
    tr = solve_trim(AF, 0.3, 0.2)
    t = command_targets(tr.command, ActuatorParams.from_airframe(AF), np.zeros(8))
    assert np.allclose(t, state_to_array(tr.actuators), rtol=1e-14, atol=1e-12)
    assert tr.command.armed
    assert np.isclose(np.linalg.norm(tr.q_WB), 1.0)


def test_holding_a_pitch_needs_a_tilt_of_about_minus_theta():
    tr = solve_trim(AF, 0.3)
    assert tr.actuators.alpha1 == pytest.approx(-0.3, abs=0.03)
    assert tr.actuators.alpha3 == pytest.approx(-0.3, abs=0.03)


def test_non_reversible_tail_cannot_trim_where_the_tail_must_pull():
    afn = dataclasses.replace(AF, tail_reversible=False, dihedral=0.0)
    with pytest.raises(TrimError):
        solve_trim(afn, -0.6)
    assert math.isfinite(solve_trim(dataclasses.replace(AF, tail_reversible=False), 0.0).residual)
