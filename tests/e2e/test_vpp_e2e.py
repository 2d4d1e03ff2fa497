"""Blade pitch over MAVLink (design.md §3.8, §4.8, §6.1): NI_ALLOC_MODE 2 flies on the measured
pitch over UDP, an in-flight PARAM_SET to mode 1 moves the rotors to their governed speed while
the vehicle holds its altitude, and a mode that does not exist is refused."""

from __future__ import annotations

import pytest
from test_autopilot_e2e import land_and_disarm, take_off

from gcs_scripts.client.vehicle import Vehicle

pytestmark = pytest.mark.e2e


def outputs(v: Vehicle, n: int, timeout_s: float = 10.0) -> list[list[float]]:
    """The next ``n`` ACTUATOR_OUTPUT_STATUS: the eight normalised channels (w1, tail, w3, a1, a3,
    b1, b2, b3)."""
    out = []
    for _ in range(n):
        m = v.wait_message("ACTUATOR_OUTPUT_STATUS", timeout_s=timeout_s)
        out.append(list(m.actuator[:8]))
    return out


def test_mode_2_flies_over_udp_and_switches_to_mode_1_in_flight(start_pair):
    pair = start_pair(params={"NI_ALLOC_MODE": 2, "NI_ACT_FB": 1})
    v = pair.connect()
    take_off(v, 2.0)
    v.wait_altitude(1.9, 2.1, hold_s=2.0, timeout_s=20)
    hover = outputs(v, 10)
    assert all(c[1] > 0.0 for c in hover)  # mode 2: the tail turns one way (its thrust sign is pitch)
    assert v.get_param("NI_ALLOC_MODE") == 2.0
    # in flight to mode 1: the main rotors go to the governed speed, pitch takes the thrust
    assert v.set_param("NI_ALLOC_MODE", 1) == 1.0
    v.wait_altitude(1.9, 2.1, hold_s=3.0, timeout_s=20)
    gov = outputs(v, 10)
    assert all(abs(c[0] - 0.75) < 1e-6 and abs(c[2] - 0.75) < 1e-6 for c in gov)
    assert all(c[5] < 0.0 and c[7] < 0.0 for c in gov)  # above the hover speed: less pitch than beta0
    # a mode that does not exist is refused and changes nothing
    assert v.set_param("NI_ALLOC_MODE", 3, check=False) == 1.0
    assert v.get_param("NI_ALLOC_MODE") == 1.0
    land_and_disarm(v)
