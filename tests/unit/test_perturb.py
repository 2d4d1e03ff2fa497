"""Plant-only perturbations (sitl/perturb.py, design.md §3.7): parser, application, sim overrides."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.model.airframe import DEFAULT_AIRFRAME_PATH, Airframe
from autopilot.model.sim_config import load_sim_config
from sitl.perturb import (
    AIRFRAME_FIELDS,
    DEG_FIELDS,
    GROUPS,
    POSITIVE_FIELDS,
    PlantChange,
    apply_plant_changes,
    apply_sim_overrides,
    describe,
    parse_plant_spec,
    plant_changes_from_sim,
)

AF = Airframe.from_yaml()
SIM = load_sim_config()


def test_factor_and_value_specs_parse():
    assert parse_plant_spec("mass=x1.2") == PlantChange("mass", factor=1.2)
    assert parse_plant_spec(" motor_tau = 0.06 ") == PlantChange("motor_tau", value=0.06)
    assert parse_plant_spec("C_T=X2.5") == PlantChange("C_T", factor=2.5)
    assert parse_plant_spec("inertia=x 3").members == ("Ixx", "Iyy", "Izz", "Ixz")


@pytest.mark.parametrize("text, words", [
    ("wingspan=x2", "unknown name 'wingspan'"),
    ("mass", "expected NAME=VALUE"),
    ("=x2", "expected NAME=VALUE"),
    ("mass=", "expected NAME=VALUE"),
    ("mass=xabc", "not a number"),
    ("mass=nan", "finite"),
    ("mass=xinf", "finite"),
    ("mass=x0", "factor must be > 0"),
    ("mass=x-1", "factor must be > 0"),
    ("mass=0", "mass must be > 0"),
    ("motor_tau=-0.1", "motor_tau must be > 0"),
    ("inertia=0.1", "takes only a factor"),
    ("tail_reversible=1", "unknown name"),
    ("source=x1", "unknown name"),
])
def test_bad_specs_are_one_line_value_errors(text, words):
    with pytest.raises(ValueError) as err:
        parse_plant_spec(text)
    assert words in str(err.value) and "\n" not in str(err.value)


def test_unknown_name_lists_every_field_and_group():
    with pytest.raises(ValueError) as err:
        parse_plant_spec("nope=1")
    for name in (*AIRFRAME_FIELDS, *GROUPS):
        assert name in str(err.value)


def test_fields_are_the_numeric_airframe_fields_and_degrees_match_the_yaml():
    raw = yaml.safe_load(DEFAULT_AIRFRAME_PATH.read_text())
    assert set(AIRFRAME_FIELDS) == {k for k, v in raw.items() if not isinstance(v["value"], bool)}
    assert DEG_FIELDS == {k for k, v in raw.items() if v["unit"] == "deg"}


def test_apply_returns_a_new_airframe_and_leaves_the_input_untouched():
    before = dataclasses.asdict(AF)
    out = apply_plant_changes(AF, ["mass=x1.2", "C_T=x2", "motor_tau=0.06", "tilt_max=80"])
    assert dataclasses.asdict(AF) == before
    assert out is not AF
    assert out.mass == pytest.approx(6.0)
    assert out.C_T_main == 2 * AF.C_T_main and out.C_T_tail == 2 * AF.C_T_tail
    assert out.motor_tau == 0.06
    assert out.tilt_max == pytest.approx(math.radians(80))
    assert out.K[3, 1] == pytest.approx(2 * AF.K[3, 1])   # derived quantities follow the change
    assert "plant: mass=x1.2" in out.source


def test_no_changes_is_the_same_airframe():
    assert apply_plant_changes(AF, []) == AF


def test_inertia_group_scales_the_whole_tensor():
    out = apply_plant_changes(AF, ["inertia=x3.5"])
    np.testing.assert_allclose(out.inertia, 3.5 * AF.inertia)
    np.testing.assert_allclose(out.inertia_inv @ out.inertia, np.eye(3), atol=1e-12)


def test_an_invalid_inertia_tensor_is_refused():
    with pytest.raises(ValueError, match="positive definite"):
        apply_plant_changes(AF, ["Ixz=1.0"])


def test_describe_records_the_specs_and_the_resulting_values():
    d = describe(["C_T=x2.5", "mass=6.5"], AF, sim_overrides=["sensors.fix_latency=0.04"])
    assert d["C_T"]["factor"] == 2.5
    assert d["C_T"]["result"] == {"C_T_main": pytest.approx(0.005), "C_T_tail": pytest.approx(0.0025)}
    assert d["mass"] == {"value": 6.5, "result": {"mass": 6.5}}
    assert d["sim"] == {"sensors.fix_latency": 0.04}
    json.dumps(d, allow_nan=False)
    assert describe([]) == {}


def test_sim_overrides_are_typed_like_the_yaml_and_copy_the_config():
    out = apply_sim_overrides(SIM, ["sensors.fix_latency=0.04", "sensors.noiseless=true",
                                    "link.imu_rate_hz=200", "wind.model=dryden", "wind.dryden_sigma=1.5",
                                    "sensors.mag_field_ned=[0.2, 0.0, 0.4]"])
    assert out["sensors"]["fix_latency"] == 0.04
    assert out["sensors"]["noiseless"] is True
    assert out["link"]["imu_rate_hz"] == 200 and isinstance(out["link"]["imu_rate_hz"], int)
    assert out["wind"]["model"] == "dryden" and out["wind"]["dryden_sigma"] == 1.5
    assert out["sensors"]["mag_field_ned"] == [0.2, 0.0, 0.4]
    assert SIM["sensors"]["fix_latency"] == 0.010 and SIM["sensors"]["noiseless"] is False


@pytest.mark.parametrize("text, words", [
    ("sensors.nope=1", "unknown key 'nope'"),
    ("nosection.key=1", "unknown section"),
    ("fix_latency=0.04", "section.key=value"),
    ("sensors.fix_latency", "section.key=value"),
    ("sensors.fix_latency=abc", "expected a number"),
    ("sensors.fix_latency=.nan", "finite"),
    ("sensors.noiseless=1", "true or false"),
    ("link.imu_rate_hz=100.5", "integer"),
    ("sensors.mag_field_ned=[1, 2]", "list of 3"),
    ("plant.changes=[mass=x2]", "--plant"),
])
def test_bad_sim_overrides_are_one_line_value_errors(text, words):
    with pytest.raises(ValueError) as err:
        apply_sim_overrides(SIM, [text])
    assert words in str(err.value) and "\n" not in str(err.value)


def test_the_sim_yaml_plant_section_is_empty_by_default_and_uses_the_same_syntax():
    assert plant_changes_from_sim(SIM) == []
    cfg = {**SIM, "plant": {"changes": ["mass=x1.2", "C_T=x0.9"]}}
    assert plant_changes_from_sim(cfg) == [PlantChange("mass", factor=1.2), PlantChange("C_T", factor=0.9)]
    with pytest.raises(ValueError, match="must be a list"):
        plant_changes_from_sim({"plant": {"changes": "mass=x1.2"}})


# --- properties --------------------------------------------------------------------------------------
_NAMES = st.sampled_from([*AIRFRAME_FIELDS, *GROUPS])
_FACTORS = st.floats(min_value=1e-3, max_value=1e3, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=30))
def test_the_parser_never_raises_anything_but_value_error(text):
    try:
        ch = parse_plant_spec(text)
    except ValueError as exc:
        assert "\n" not in str(exc)
    else:
        assert ch.name in AIRFRAME_FIELDS or ch.name in GROUPS
        assert (ch.factor is None) != (ch.value is None)


@settings(max_examples=200, deadline=None)
@given(_NAMES, _FACTORS)
def test_a_factor_spec_round_trips_and_scales_every_member(name, factor):
    ch = parse_plant_spec(f"{name}=x{factor!r}")
    assert ch == PlantChange(name, factor=factor)
    assert parse_plant_spec(ch.text) == ch
    try:
        out = apply_plant_changes(AF, [ch])
    except ValueError as exc:  # only a non-definite tensor (Ixx, Iyy, Izz or Ixz alone) is refused,
        # or a blade that no longer trims at its nominal pitch (design.md §3.8)
        blade = ("C_T", "C_T_main", "C_T_tail", "C_To_main", "C_To_tail", "r_main", "r_tail", "blades_main",
                 "chord_main", "blades_tail", "chord_tail", "lift_slope", "stall_aoa", "pitch_min_main",
                 "pitch_max_main", "pitch_min_tail", "pitch_max_tail")
        assert (("positive definite" in str(exc) and name in ("Ixx", "Izz", "Ixz"))
                or ("blade model:" in str(exc) and name in blade)), str(exc)
        return
    for m in ch.members:
        assert getattr(out, m) == getattr(AF, m) * factor
    for m in set(AIRFRAME_FIELDS) - set(ch.members):
        assert getattr(out, m) == getattr(AF, m)
    for m in POSITIVE_FIELDS:
        assert getattr(out, m) > 0


@settings(max_examples=100, deadline=None)
@given(st.sampled_from(sorted(POSITIVE_FIELDS - {"Ixx", "Iyy", "Izz"})),
       st.floats(allow_nan=True, allow_infinity=True))
def test_a_value_spec_is_accepted_only_when_finite_and_positive(name, v):
    try:
        ch = parse_plant_spec(f"{name}={v!r}")
    except ValueError:
        assert not (math.isfinite(v) and v > 0)
        return
    assert math.isfinite(v) and v > 0
    try:
        out = apply_plant_changes(AF, [ch])
    except ValueError as exc:  # a blade that no longer trims at its nominal pitch (design.md §3.8)
        assert "blade model:" in str(exc) and name not in ("mass", "motor_tau", "servo_tau", "pitch_tau")
        return
    assert getattr(out, name) == pytest.approx(math.radians(v) if name in DEG_FIELDS else v)
