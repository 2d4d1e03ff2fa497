"""Without a position fix, a height the barometer keeps rejecting is reset to it (ekf.py).

A touchdown transient can push the baro innovation past its gate; with the fix gone nothing
else aids the vertical channel, so without the reset it would integrate freely (the
estimator-failure landing of tests/e2e/test_autopilot_e2e.py used to climb to 31 m).
"""

import numpy as np

from autopilot.estimation.ekf import EkfConfig, Navig8EKF
from autopilot.model.datatypes import BaroSample, ImuSample, MagSample
from autopilot.model.frames import w_from_ned

G = 9.81
MAG_W = w_from_ned([0.21, 0.0, 0.43])


def test_a_rejected_height_is_reset_to_the_barometer_when_the_fix_is_gone():
    ekf = Navig8EKF(EkfConfig.defaults(MAG_W, G))
    # a confident but wrong height: 5 m above the truth with a tiny variance, so the gate
    # rejects the barometer (its own offset uncertainty EKF_BARO_P0 = 1 m admits ~3.9 m)
    P0 = np.diag(np.repeat([1e-4, 1e-4, 1e-3, 1e-4, 1e-4], 3) ** 2)
    ekf.initialise(0, np.array([0.0, 0.0, 5.0]), np.zeros(3), np.array([1.0, 0, 0, 0]), P0=P0)
    for k in range(1, 301):                      # 3 s at 100 Hz, at rest, baro at 50 Hz
        t = k * 10_000
        ekf.predict(ImuSample(t, np.zeros(3), np.array([0.0, 0.0, G])))
        ekf.update_mag(MagSample(t, MAG_W.copy()))
        if k % 2 == 0:
            ekf.update_baro(BaroSample(t, 0.0, 1013.25))
    nav = ekf.nav()
    assert abs(nav.pos_W[2]) < 0.3, nav.pos_W
    assert abs(nav.vel_W[2]) < 0.3, nav.vel_W
    assert ekf.health().resets >= 1
