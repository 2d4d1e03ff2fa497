"""Home-relative geodetic conversion round trips (autopilot.model.geo)."""

import pytest

from autopilot.model.geo import Home


def test_local_global_round_trip():
    home = Home(51.0784, -114.134, 1111.0)
    for ned in [(0, 0, 0), (12.5, -7.25, -3.0), (-250.0, 400.0, 10.0)]:
        back = home.to_local(*home.to_global(*ned))
        assert back == pytest.approx(ned, abs=1e-6)


def test_one_degree_of_latitude_is_about_111_km():
    home = Home(0.0, 0.0, 0.0)
    lat, lon, alt = home.to_global(111319.49, 0.0, 0.0)
    assert lat == pytest.approx(1.0, abs=1e-5)
    assert alt == 0.0
