"""The Navig8 airframe: constants of paper Table 3 and the controller's effectiveness K.

Loaded from ``params/navig8.yaml`` (design.md §3.1). Both processes use it: the plant as
its physics, the autopilot as its model. Nothing here has a default: a missing entry is a
:class:`ConfigError`.

Control effectiveness (paper Eq. 6-8, signs restored, design.md §4.1)::

    [L M N X Z]^T = K U,   U = (ω1² cos α1, ω1² sin α1, ω3² cos α3, ω3² sin α3, ω2² (signed))
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from functools import cached_property
from pathlib import Path

import numpy as np
import yaml

from autopilot.model.rotor import BladeModel

__all__ = ["ConfigError", "Airframe", "DEFAULT_AIRFRAME_PATH", "load_yaml_file"]

PARAMS_DIR = Path(__file__).resolve().parents[2] / "params"
DEFAULT_AIRFRAME_PATH = PARAMS_DIR / "navig8.yaml"
#: Blade and pitch-servo entries that must be > 0 (design.md §3.8).
BLADE_POSITIVE = ("blades_main", "chord_main", "blades_tail", "chord_tail", "lift_slope", "stall_aoa",
                  "pitch_tau", "pitch_rate_max")


class ConfigError(ValueError):
    """A configuration file is missing, malformed or out of range. Process shells turn it
    into a one-line message and exit code 2."""


def load_yaml_file(path) -> dict:
    """Read a YAML mapping, turning every failure into a :class:`ConfigError`."""
    path = Path(path)
    try:
        with open(path, encoding="utf-8") as f:
            data = yaml.safe_load(f)
    except FileNotFoundError as exc:
        raise ConfigError(f"{path}: no such file") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc}") from exc
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return data


@dataclass(frozen=True)
class Airframe:
    """Vehicle constants in SI units (angles in rad). Field names follow navig8.yaml."""

    mass: float
    gravity: float
    air_density: float
    a: float
    b: float
    c: float
    d: float
    e: float
    C_T_main: float
    C_To_main: float
    C_T_tail: float
    C_To_tail: float
    A_main: float
    A_tail: float
    r_main: float
    r_tail: float
    Ixx: float
    Iyy: float
    Izz: float
    Ixz: float
    dihedral: float  # rad
    omega_main_max: float
    omega_tail_max: float
    tilt_max: float  # rad
    motor_tau: float
    servo_tau: float
    servo_rate_max: float
    tail_reversible: bool
    blades_main: float
    chord_main: float
    blades_tail: float
    chord_tail: float
    lift_slope: float
    stall_aoa: float  # rad
    pitch_min_main: float  # rad (physical blade pitch β)
    pitch_max_main: float  # rad
    pitch_min_tail: float  # rad
    pitch_max_tail: float  # rad
    pitch_tau: float
    pitch_rate_max: float
    source: str = field(default="", compare=False)

    # --- loading -------------------------------------------------------------------------
    @classmethod
    def from_yaml(cls, path=DEFAULT_AIRFRAME_PATH) -> Airframe:
        """Load and validate an airframe file; degrees are converted to radians here."""
        raw = load_yaml_file(path)
        names = [f.name for f in fields(cls) if f.name != "source"]
        unknown = sorted(set(raw) - set(names))
        if unknown:
            raise ConfigError(f"{path}: unknown airframe entries {unknown}")
        values = {}
        for name in names:
            if name not in raw:
                raise ConfigError(f"{path}: missing airframe entry '{name}' (no safe default)")
            entry = raw[name]
            if not isinstance(entry, dict) or "value" not in entry:
                raise ConfigError(f"{path}: entry '{name}' must be a mapping with 'value' and 'unit'")
            v = entry["value"]
            unit = str(entry.get("unit", ""))
            if name == "tail_reversible":
                if not isinstance(v, bool):
                    raise ConfigError(f"{path}: '{name}' must be true or false")
                values[name] = v
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"{path}: '{name}' must be a finite number, got {v!r}")
            v = float(v)
            if unit == "deg":
                v = math.radians(v)
            values[name] = v
        for positive in ("mass", "gravity", "air_density", "Ixx", "Iyy", "Izz", "omega_main_max",
                         "omega_tail_max", "tilt_max", "motor_tau", "servo_tau", "servo_rate_max",
                         "C_T_main", "C_T_tail", "A_main", "A_tail", "r_main", "r_tail", *BLADE_POSITIVE):
            if values[positive] <= 0:
                raise ConfigError(f"{path}: '{positive}' must be > 0, got {values[positive]}")
        af = cls(**values, source=str(path))
        if np.any(np.linalg.eigvalsh(af.inertia) <= 0):
            raise ConfigError(f"{path}: the inertia tensor is not positive definite")
        try:
            af.check_blades()
        except ValueError as exc:
            raise ConfigError(f"{path}: {exc}") from exc
        return af

    # --- variable-pitch blades (design.md §3.8) ------------------------------------------------
    @cached_property
    def blade_main(self) -> BladeModel:
        """The main rotors' blade, calibrated to Table 3's C_T and C_To (:mod:`autopilot.model.rotor`)."""
        return BladeModel.calibrate(self.C_T_main, self.C_To_main, self.blades_main, self.chord_main,
                                    self.r_main, self.lift_slope, self.stall_aoa, self.pitch_min_main,
                                    self.pitch_max_main)

    @cached_property
    def blade_tail(self) -> BladeModel:
        """The tail rotor's blade, calibrated to Table 3's C_T2 and C_To2."""
        return BladeModel.calibrate(self.C_T_tail, self.C_To_tail, self.blades_tail, self.chord_tail,
                                    self.r_tail, self.lift_slope, self.stall_aoa, self.pitch_min_tail,
                                    self.pitch_max_tail)

    def check_blades(self) -> None:
        """ValueError unless both blades calibrate and the nominal pitch β0 (the hover trim of
        the paper's configuration) lies strictly inside each pitch range and below stall; a
        reversible tail also needs negative pitch in its range (its reverse thrust). Every
        message starts "blade model:"."""
        try:
            self.blade_main, self.blade_tail  # noqa: B018 - calibrate both
        except ValueError as exc:
            raise ValueError(str(exc)) from None
        for name, blade in (("main", self.blade_main), ("tail", self.blade_tail)):
            lo, hi = blade.pitch_min, blade.pitch_max
            b0 = blade.theta0
            if not lo < b0 < hi:
                raise ValueError(f"blade model: pitch range [{math.degrees(lo):.2f}, "
                                 f"{math.degrees(hi):.2f}] deg of the {name} rotor leaves no hover trim: "
                                 f"the nominal pitch beta0 = "
                                 f"{math.degrees(b0):.2f} deg (Table 3's C_T) is outside it")
            if not b0 < blade.theta_stall:
                raise ValueError(f"blade model: the {name} rotor stalls (at "
                                 f"{math.degrees(blade.theta_stall):.2f} deg) below its nominal pitch "
                                 f"{math.degrees(b0):.2f} deg")
        if self.tail_reversible and not self.pitch_min_tail < 0.0:
            raise ValueError("blade model: a reversible tail needs negative pitch in its range "
                             "(pitch_min_tail < 0)")

    # --- rotor constants (paper Eq. 3-4) -----------------------------------------------------
    @property
    def k_T_main(self) -> float:
        """k_T1 = k_T3 = ½ C_T ρ A r² [N·s²]."""
        return 0.5 * self.C_T_main * self.air_density * self.A_main * self.r_main**2

    @property
    def k_To_main(self) -> float:
        """k_To1 = k_To3 = ½ C_To ρ A r³ [N·m·s²]."""
        return 0.5 * self.C_To_main * self.air_density * self.A_main * self.r_main**3

    @property
    def k_T_tail(self) -> float:
        """k_T2 [N·s²]."""
        return 0.5 * self.C_T_tail * self.air_density * self.A_tail * self.r_tail**2

    @property
    def k_To_tail(self) -> float:
        """k_To2 [N·m·s²]."""
        return 0.5 * self.C_To_tail * self.air_density * self.A_tail * self.r_tail**3

    # --- geometry ---------------------------------------------------------------------------
    @property
    def p1(self) -> np.ndarray:
        """Left main rotor position in B [m]."""
        return np.array([self.a, self.b, self.c])

    @property
    def p3(self) -> np.ndarray:
        """Right main rotor position in B [m]."""
        return np.array([self.a, -self.b, self.c])

    @property
    def p2(self) -> np.ndarray:
        """Tail rotor position in B [m]."""
        return np.array([self.d, 0.0, self.e])

    @cached_property
    def inertia(self) -> np.ndarray:
        """I = [[Ixx, 0, -Ixz], [0, Iyy, 0], [-Ixz, 0, Izz]] (design.md §3.4)."""
        return np.array([[self.Ixx, 0.0, -self.Ixz], [0.0, self.Iyy, 0.0], [-self.Ixz, 0.0, self.Izz]])

    @cached_property
    def inertia_inv(self) -> np.ndarray:
        return np.linalg.inv(self.inertia)

    def rotor_axes(self, alpha1: float, alpha3: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Thrust axes n1, n2, n3 in B (design.md §3.2)."""
        sg, cg = math.sin(self.dihedral), math.cos(self.dihedral)
        n1 = np.array([math.sin(alpha1), -sg * math.cos(alpha1), cg * math.cos(alpha1)])
        n3 = np.array([math.sin(alpha3), sg * math.cos(alpha3), cg * math.cos(alpha3)])
        return n1, np.array([0.0, 0.0, 1.0]), n3

    @property
    def hover_thrust(self) -> float:
        return self.mass * self.gravity

    # --- control effectiveness (paper Eq. 6-8) ----------------------------------------------
    @cached_property
    def K(self) -> np.ndarray:
        """5x5 effectiveness: rows L, M, N, X, Z; columns u1..u5 (design.md §4.1)."""
        kT, kTo, kT2, kTo2 = self.k_T_main, self.k_To_main, self.k_T_tail, self.k_To_tail
        a, b, c, d = self.a, self.b, self.c, self.d
        cg = math.cos(self.dihedral)
        return np.array([
            [kT * b * cg, kTo, -kT * b * cg, -kTo, 0.0],            # L
            [-kT * a * cg, kT * c, -kT * a * cg, kT * c, -kT2 * d],  # M
            [kTo * cg, -kT * b, -kTo * cg, kT * b, kTo2],            # N
            [0.0, kT, 0.0, kT, 0.0],                                 # X
            [kT * cg, 0.0, kT * cg, 0.0, kT2],                       # Z
        ])

    @cached_property
    def K_inv(self) -> np.ndarray:
        """K⁻¹, computed once (paper Eq. 9)."""
        return np.linalg.inv(self.K)

    def U_from_actuators(self, omega1: float, omega2_signed_sq: float, omega3: float,
                         alpha1: float, alpha3: float) -> np.ndarray:
        """U of Eq. 6 from rotor speeds [rad/s] and tilts [rad]; ``omega2_signed_sq`` = ω2|ω2|."""
        w1s, w3s = omega1 * omega1, omega3 * omega3
        return np.array([w1s * math.cos(alpha1), w1s * math.sin(alpha1),
                         w3s * math.cos(alpha3), w3s * math.sin(alpha3), omega2_signed_sq])
