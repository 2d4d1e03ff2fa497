"""The parameter store: range checks, float32 values, atomic persistence, and the real schema's metadata."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
import yaml

from autopilot.model.airframe import ConfigError
from autopilot.params.store import SCHEMA_DIR, Constraint, ParamError, ParamSpec, ParamStore, load_schema


def spec(name, default, lo, hi, type_="float"):
    return ParamSpec(name=name, group="test", default=float(np.float32(default)), min=lo, max=hi, unit="m",
                     description=f"{name} for tests", type=type_)


SPECS = {s.name: s for s in [spec("TST_GAIN", 1.5, 0.0, 10.0), spec("TST_OTHER", -2.0, -5.0, 5.0),
                              spec("TST_MODE", 0, 0, 3, "int")]}


@pytest.fixture
def path(tmp_path):
    return tmp_path / "params" / "autopilot.yaml"


@pytest.fixture
def store(path):
    return ParamStore(SPECS, path)


def test_set_stores_and_returns_the_float32_value(store):
    v = store.set("TST_GAIN", 0.1)
    assert v == float(np.float32(0.1)) and store["TST_GAIN"] == v and v != 0.1


def test_accepted_values_are_persisted_and_reloaded(store, path):
    store.set("TST_GAIN", 2.25)
    store.set("TST_OTHER", 0.3)
    again = ParamStore(SPECS, path)
    assert again["TST_GAIN"] == 2.25 and again["TST_OTHER"] == float(np.float32(0.3))
    assert again["TST_MODE"] == 0.0  # defaults are not written
    assert set(yaml.safe_load(path.read_text())) == {"TST_GAIN", "TST_OTHER"}


@pytest.mark.parametrize("name, value", [
    ("TST_GAIN", 10.5), ("TST_GAIN", -0.1), ("TST_GAIN", math.nan), ("TST_GAIN", math.inf),
    ("TST_GAIN", "3"), ("TST_GAIN", True), ("TST_MODE", 1.5), ("TST_NOPE", 1.0), ("TST_GAIN", 10**400),
])
def test_bad_names_and_values_are_refused_with_nothing_changed_or_written(store, path, name, value):
    store.set("TST_OTHER", 1.0)
    before_text, before = path.read_text(), store.snapshot()
    calls = []
    store.on_change(lambda n, v: calls.append(n))
    with pytest.raises(ParamError):
        store.set(name, value)
    assert store.snapshot() == before and path.read_text() == before_text and calls == []


def test_a_crash_during_the_rename_keeps_the_old_file_and_the_old_value(store, path, monkeypatch):
    store.set("TST_GAIN", 3.0)
    old_text = path.read_text()

    def crash(src, dst):
        raise OSError("simulated power loss during rename")

    monkeypatch.setattr(os, "replace", crash)
    calls = []
    store.on_change(lambda n, v: calls.append(n))
    with pytest.raises(ParamError, match="persist"):
        store.set("TST_GAIN", 4.0)
    assert store["TST_GAIN"] == 3.0 and calls == []
    assert path.read_text() == old_text
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]  # no temporary file left behind
    monkeypatch.undo()
    assert ParamStore(SPECS, path)["TST_GAIN"] == 3.0


def test_a_crash_while_writing_the_temporary_file_keeps_the_old_file(store, path, monkeypatch):
    store.set("TST_GAIN", 3.0)
    old_text = path.read_text()

    def crash(fd):
        raise OSError("simulated disk failure in fsync")

    monkeypatch.setattr(os, "fsync", crash)
    with pytest.raises(ParamError):
        store.set("TST_OTHER", 4.0)
    monkeypatch.undo()
    assert store["TST_OTHER"] == -2.0 and path.read_text() == old_text
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]


def test_listeners_see_each_accepted_change_once(store):
    calls = []
    store.on_change(lambda n, v: calls.append((n, v)))
    store.set("TST_GAIN", 2.0)
    store.set("TST_GAIN", 2.0)  # unchanged: no announcement
    assert calls == [("TST_GAIN", 2.0)]


@pytest.mark.parametrize("bad, why", [("TST_NOPE: 1.0", "unknown parameter 'TST_NOPE'"),
                                      ("TST_GAIN: 99.0", "TST_GAIN: 99 out of range"),
                                      ("TST_GAIN: fast", "TST_GAIN: not a number"),
                                      ("TST_GAIN: .nan", "TST_GAIN: value must be finite"),
                                      ("TST_MODE: 1.5", "TST_MODE: must be a whole number"),
                                      ("TST_GAIN: 1" + "0" * 400, "TST_GAIN: value out of any range"),
                                      ("TST_MODE: -1" + "0" * 400, "TST_MODE: value out of any range")])
def test_a_bad_entry_in_the_values_file_is_reported_by_name_and_file_and_the_rest_is_used(path, bad, why):
    path.parent.mkdir(parents=True)
    text = f"TST_OTHER: 3.0\n{bad}\n"
    path.write_text(text)
    store = ParamStore(SPECS, path)
    assert store["TST_OTHER"] == 3.0  # the rest of the file applies
    assert store["TST_GAIN"] == SPECS["TST_GAIN"].default and store["TST_MODE"] == 0.0
    (problem,) = store.load_problems
    assert problem.startswith(str(path)) and why in problem
    assert path.read_text() == text  # reported, not rewritten


def test_a_values_file_that_is_not_a_mapping_is_a_config_error(path):
    path.parent.mkdir(parents=True)
    for text in ("- 1\n- 2\n", "TST_GAIN: [1, 2\n"):
        path.write_text(text)
        with pytest.raises(ConfigError):
            ParamStore(SPECS, path)


CHECKED = {**SPECS, "TST_CUT": ParamSpec(name="TST_CUT", group="test", default=10.0, min=0.5, max=200.0,
                                          unit="Hz", description="a cut-off",
                                          check_expr="TST_CUT < 0.5 * LOOP_HZ")}


def test_a_cross_constraint_refuses_a_set_with_nothing_changed_or_written(path):
    store = ParamStore(CHECKED, path, context={"LOOP_HZ": 100.0})
    store.set("TST_CUT", 20.0)
    before = path.read_text()
    for bad in (50.0, 60.0, 200.0):
        with pytest.raises(ParamError, match=r"TST_CUT < 0.5 \* LOOP_HZ does not hold"):
            store.set("TST_CUT", bad)
    assert store["TST_CUT"] == 20.0 and path.read_text() == before
    assert store.set("TST_CUT", 49.0) == 49.0


def test_a_cross_constraint_needing_the_loop_rate_is_skipped_by_a_store_without_it(path):
    store = ParamStore(CHECKED, path)
    assert store.set("TST_CUT", 60.0) == 60.0  # e.g. the docs generator or a ground-side tool


def test_a_saved_value_failing_its_cross_constraint_is_replaced_by_its_default_on_load(path):
    path.parent.mkdir(parents=True)
    path.write_text("TST_CUT: 60.0\nTST_GAIN: 2.0\n")
    store = ParamStore(CHECKED, path, context={"LOOP_HZ": 100.0})
    assert store["TST_CUT"] == 10.0 and store["TST_GAIN"] == 2.0
    (problem,) = store.load_problems
    assert "TST_CUT" in problem and "LOOP_HZ = 100" in problem and "default 10 used" in problem


@pytest.mark.parametrize("expr", ["__import__('os')", "TST_CUT", "TST_CUT < f(1)", "TST_CUT == 1",
                                  "TST_CUT < 'a'", "TST_CUT < LOOP_HZ ** 2"])
def test_a_cross_constraint_is_only_an_inequality_of_names_numbers_and_arithmetic(expr):

    with pytest.raises(ValueError):
        Constraint(expr)


def test_the_real_filter_cut_off_is_checked_against_the_loop_nyquist_rate():
    store = ParamStore(load_schema(), None, persist=False, context={"LOOP_HZ": 100.0})
    for bad in (50.0, 60.0):
        with pytest.raises(ParamError, match="NI_FILT_HZ"):
            store.set("NI_FILT_HZ", bad)
    assert store.set("NI_FILT_HZ", 45.0) == 45.0


def test_stale_temp_files_are_removed_and_the_file_keeps_its_mode(path):
    path.parent.mkdir(parents=True)
    path.write_text("TST_GAIN: 2.0\n")
    os.chmod(path, 0o640)
    stale = [path.parent / f".{path.name}.abc{i}.tmp" for i in range(3)]
    for t in stale:
        t.write_text("half a write")
    other = path.parent / ".other.yaml.x.tmp"
    other.write_text("not ours")
    store = ParamStore(SPECS, path)
    assert not any(t.exists() for t in stale) and other.exists()
    store.set("TST_GAIN", 3.0)
    assert (path.stat().st_mode & 0o777) == 0o640
    assert sorted(p.name for p in path.parent.iterdir()) == sorted([path.name, other.name])


def test_a_new_values_file_gets_the_umask_mode_not_0600(path):
    old = os.umask(0o022)
    try:
        ParamStore(SPECS, path).set("TST_GAIN", 3.0)
    finally:
        os.umask(old)
    assert (path.stat().st_mode & 0o777) == 0o644


def test_indices_are_the_sorted_names_and_stable(store):
    assert store.names() == sorted(SPECS)
    assert [store.index(n) for n in store.names()] == list(range(len(store)))
    assert store.name_at(1) == store.names()[1]
    with pytest.raises(ParamError):
        store.name_at(len(store))


# --- meta-test over the real schema --------------------------------------------------------------
def _raw_schema_entries():
    for path in sorted(SCHEMA_DIR.glob("*.yaml")):
        doc = yaml.safe_load(path.read_text())
        for name, entry in (doc.get("params") or {}).items():
            yield path.name, name, entry


def test_every_declared_parameter_has_description_unit_min_max_and_a_default_in_range():
    entries = list(_raw_schema_entries())
    assert entries, f"no parameters declared in {SCHEMA_DIR}"
    for fname, name, e in entries:
        where = f"{fname}: {name}"
        assert len(name) <= 16 and name == name.upper(), where
        for key in ("description", "unit", "min", "max", "default"):
            assert key in e, f"{where} lacks {key}"
        assert isinstance(e["description"], str) and e["description"].strip(), f"{where}: empty description"
        assert isinstance(e["unit"], str), f"{where}: unit must be a string ('' if dimensionless)"
        lo, hi, d = float(e["min"]), float(e["max"]), float(e["default"])
        assert all(math.isfinite(v) for v in (lo, hi, d)), where
        assert lo <= d <= hi, f"{where}: default {d} outside [{lo}, {hi}]"
        if e.get("type") == "int":
            assert d == round(d), f"{where}: integer parameter with a fractional default"


def test_the_real_schema_loads_into_a_store_with_every_default():
    specs = load_schema(SCHEMA_DIR)
    store = ParamStore(specs, None, persist=False)
    assert len(store) == len(list(_raw_schema_entries()))
    for name, s in specs.items():
        assert store[name] == s.default == float(np.float32(s.default))
