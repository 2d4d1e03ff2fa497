"""Settings of the Navig8 EKF (autopilot/estimation/ekf.py) and their parameter names
(params/schema/estimator.yaml, design.md §5)."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from autopilot.params.store import ParamStore, load_schema

__all__ = ["EkfConfig", "PARAM_NAMES"]

#: EkfConfig field -> parameter name (params/schema/estimator.yaml)
PARAM_NAMES = {
    "gyro_noise": "EKF_GYR_NOISE", "accel_noise": "EKF_ACC_NOISE", "gyro_bias_rw": "EKF_GYR_BRW",
    "accel_bias_rw": "EKF_ACC_BRW", "fix_noise": "EKF_FIX_NOISE", "mag_noise": "EKF_MAG_NOISE",
    "baro_noise": "EKF_BARO_NOISE", "baro_drift_rw": "EKF_BARO_DRIFT", "baro_p0": "EKF_BARO_P0",
    "baro_mode": "EKF_BARO_MODE", "fix_gate_p": "EKF_FIX_GATE", "mag_gate_p": "EKF_MAG_GATE",
    "baro_gate_p": "EKF_BARO_GATE", "horizon_s": "EKF_HORIZON", "imu_timeout_s": "EKF_IMU_TOUT",
    "fix_timeout_s": "EKF_FIX_TOUT", "div_pos_sd": "EKF_DIV_POS_SD", "div_att_sd": "EKF_DIV_ATT_SD",
    "div_reject": "EKF_DIV_REJECT", "div_nis": "EKF_DIV_NIS", "nis_window": "EKF_NIS_WINDOW",
    "align_time_s": "EKF_ALIGN_TIME", "p0_pos": "EKF_P0_POS", "p0_vel": "EKF_P0_VEL",
    "p0_att": "EKF_P0_ATT", "p0_gbias": "EKF_P0_GBIAS", "p0_abias": "EKF_P0_ABIAS",
    "fix_reset": "EKF_FIX_RESET", "horizon_max_s": "EKF_HORIZON_MAX", "div_resets": "EKF_DIV_RESETS",
    "div_reset_window_s": "EKF_DIV_RST_T", "sensor_iso": "EKF_SNS_ISO", "sensor_fail_sd": "EKF_SNS_FAIL",
    "sensor_timeout_s": "EKF_SNS_TOUT", "fix_jump_sd": "EKF_EVP_JMP", "fix_jump_n": "EKF_EVP_JMP_N",
    "imu_bias": "EKF_IMU_BIAS", "imu_bias_tau_s": "EKF_IMU_BIAS_T",
    "imu_bias_ratio": "EKF_IMU_BIAS_R", "imu_bias_persist_s": "EKF_IMU_BIAS_P",
    "imu_bias_hold_s": "EKF_IMU_BIAS_H",
    "imu_bias_gyro": "EKF_IMU_BIAS_GB", "imu_bias_accel": "EKF_IMU_BIAS_AB",
}
_INT_FIELDS = {"baro_mode", "div_reject", "nis_window", "fix_reset", "div_resets", "sensor_iso", "fix_jump_n",
               "imu_bias"}


@dataclass(frozen=True)
class EkfConfig:
    """Estimator settings (SI; each documented with its parameter in estimator.yaml).

    ``mag_field_W`` (3,) [gauss] and ``gravity`` [m/s²] come from the vehicle/sim config.
    ``delayed_fusion`` and ``backend`` are study/test switches, not flight parameters.
    """

    mag_field_W: np.ndarray
    gravity: float
    gyro_noise: float
    accel_noise: float
    gyro_bias_rw: float
    accel_bias_rw: float
    fix_noise: float
    mag_noise: float
    baro_noise: float
    baro_drift_rw: float
    baro_p0: float
    baro_mode: int
    fix_gate_p: float
    mag_gate_p: float
    baro_gate_p: float
    horizon_s: float
    imu_timeout_s: float
    fix_timeout_s: float
    div_pos_sd: float
    div_att_sd: float
    div_reject: int
    div_nis: float
    nis_window: int
    align_time_s: float
    p0_pos: float
    p0_vel: float
    p0_att: float
    p0_gbias: float
    p0_abias: float
    fix_reset: int
    horizon_max_s: float = 0.0
    div_resets: int = 0
    div_reset_window_s: float = 10.0
    sensor_iso: int = 0
    sensor_fail_sd: float = 20.0
    sensor_timeout_s: float = 0.5
    fix_jump_sd: float = 0.0
    fix_jump_n: int = 5
    imu_bias: int = 0
    imu_bias_tau_s: float = 0.1
    imu_bias_ratio: float = 1.5
    imu_bias_persist_s: float = 0.06
    imu_bias_hold_s: float = 3.0
    imu_bias_gyro: float = 0.05
    imu_bias_accel: float = 0.3
    delayed_fusion: bool = True
    backend: str = "numba"

    def __post_init__(self):
        if self.backend not in ("numba", "filterpy"):
            raise ValueError(f"EkfConfig.backend must be 'numba' or 'filterpy', got {self.backend!r}")
        if self.baro_mode not in (0, 1, 2):
            raise ValueError(f"EkfConfig.baro_mode must be 0, 1 or 2, got {self.baro_mode!r}")
        object.__setattr__(self, "mag_field_W", np.asarray(self.mag_field_W, dtype=float).reshape(3))

    @classmethod
    def from_params(cls, store, mag_field_W, gravity: float, delayed_fusion: bool = True,
                    backend: str = "numba") -> EkfConfig:
        """From an :class:`autopilot.params.ParamStore` holding the estimator group."""
        vals = {}
        for f, name in PARAM_NAMES.items():
            v = store.get(name)
            vals[f] = int(v) if f in _INT_FIELDS else float(v)
        return cls(mag_field_W=np.asarray(mag_field_W, dtype=float), gravity=float(gravity),
                   delayed_fusion=delayed_fusion, backend=backend, **vals)

    @classmethod
    def defaults(cls, mag_field_W, gravity: float, delayed_fusion: bool = True,
                 backend: str = "numba") -> EkfConfig:
        """The schema defaults (params/schema/*.yaml)."""
        return cls.from_params(ParamStore(load_schema(), None, persist=False), mag_field_W, gravity,
                               delayed_fusion, backend)

    def replace(self, **changes) -> EkfConfig:
        """A copy with some fields changed (names checked)."""
        known = {f.name for f in fields(self)}
        bad = sorted(set(changes) - known)
        if bad:
            raise TypeError(f"EkfConfig has no fields {bad}")
        vals = {f.name: getattr(self, f.name) for f in fields(self)}
        vals.update(changes)
        return EkfConfig(**vals)
