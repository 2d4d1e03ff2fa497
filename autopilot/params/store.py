"""The autopilot's parameter store: schema, range checks, YAML persistence (design.md §6.2).

Every tunable is declared once, in ``params/schema/*.yaml`` (PX4 style)::

    group: control                     # one file per group
    params:
      ATT_ROLL_P:                      # <= 16 characters, MAVLink-ready (A-Z, 0-9, _)
        default: 2.9
        min: 0.0
        max: 50.0
        unit: 1/s
        description: Roll angle P gain (angle error -> rate setpoint), paper Table 2.

A parameter may also carry a cross-constraint, ``check:``, an inequality over parameter names
and the quantities only the running process knows (``LOOP_HZ``, the control loop's rate)::

      NI_FILT_HZ:
        ...
        check: NI_FILT_HZ < 0.5 * LOOP_HZ  # a low-pass cut-off below the loop's Nyquist rate

A parameter read only when the autopilot starts (or, for the estimator's, when it initialises:
at start and after a plant restart) says so with ``reboot_required: true``: its PARAM metadata
carries ``rebootRequired``, the reference says "Applies after a restart", and a set is
answered with a STATUSTEXT saying so. Every other parameter applies when set.

A cross-constraint is checked on every set and on load, wherever the store knows every name it uses (a store
built without a ``context`` skips the checks that need one); the parameter reference shows it.

The values a user changes (over MAVLink or by editing) live in a separate *values file*
(``--params FILE``, default ``params/autopilot.yaml``): a flat ``NAME: value`` mapping that
overrides the defaults. Writes to it are atomic (temporary file, fsync, rename, fsync of the
directory), so a crash mid-write never loses or corrupts what was saved; the file keeps its
mode, and temporary files a crash left behind are removed when the store opens the file.
A file the store cannot read as a mapping is a :class:`ConfigError`. An entry that fails (an
unknown name, a value out of range, not a number, an integer beyond any float, failing a
cross-constraint, or any other exception its check raises) never makes the vehicle
unbootable: it is reported in :attr:`ParamStore.load_problems` by file and name, the default is
used, and the rest of the file applies.

All values are stored as float32 (MAVLink REAL32), so what PARAM_SET echoes is exactly what
is stored, and bytewise and C-cast encodings agree. Integer-like parameters (flags, enums)
are declared with ``type: int`` and must be whole numbers; they are still sent as REAL32.
"""

from __future__ import annotations

import ast
import math
import operator
import os
import re
import tempfile
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from autopilot.model.airframe import PARAMS_DIR, ConfigError, load_yaml_file

__all__ = ["ParamSpec", "ParamError", "ParamStore", "SCHEMA_DIR", "DEFAULT_VALUES_PATH", "load_schema"]

SCHEMA_DIR = PARAMS_DIR / "schema"
DEFAULT_VALUES_PATH = PARAMS_DIR / "autopilot.yaml"
_NAME_RE = re.compile(r"^[A-Z][A-Z0-9_]{0,15}$")
_Dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # libyaml's: the same text, faster
_SPEC_KEYS = {"default", "min", "max", "unit", "description", "type", "values", "check", "reboot_required"}


def f32(x: float) -> float:
    """Round to the nearest float32 (MAVLink REAL32) and return it as a Python float."""
    return float(np.float32(x))


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter. ``values`` maps enum values to their meaning (optional)."""

    name: str
    group: str
    default: float
    min: float
    max: float
    unit: str
    description: str
    type: str = "float"  # "float" or "int"
    values: tuple[tuple[int, str], ...] = ()
    check_expr: str = ""  # cross-constraint (module doc), "" for none
    reboot: bool = False  # read only when the autopilot (or its estimator) starts: applies after a restart

    def check(self, value) -> float:
        """The float32 value to store, or :class:`ParamError` saying why not."""
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise ParamError(f"{self.name}: not a number ({value!r})")
        try:
            v = float(value)
        except (OverflowError, ValueError) as exc:  # an integer beyond any float (10**400)
            raise ParamError(f"{self.name}: value out of any range ({str(value)[:12]}...)") from exc
        if not math.isfinite(v):
            raise ParamError(f"{self.name}: value must be finite, got {v}")
        v = f32(v)
        if v < f32(self.min) or v > f32(self.max):
            raise ParamError(f"{self.name}: {v:g} out of range [{self.min:g}, {self.max:g}] {self.unit}")
        if self.type == "int" and v != round(v):
            raise ParamError(f"{self.name}: must be a whole number, got {v:g}")
        return v


class ParamError(ValueError):
    """A parameter name or value was refused; the store is unchanged."""


def load_schema(schema_dir=SCHEMA_DIR) -> dict[str, ParamSpec]:
    """Read every ``*.yaml`` in ``schema_dir``; names must be unique across files."""
    schema_dir = Path(schema_dir)
    files = sorted(schema_dir.glob("*.yaml"))
    if not files:
        raise ConfigError(f"{schema_dir}: no parameter schema files")
    specs: dict[str, ParamSpec] = {}
    for path in files:
        raw = load_yaml_file(path)
        group = raw.get("group")
        params = raw.get("params")
        if not isinstance(group, str) or not isinstance(params, dict):
            raise ConfigError(f"{path}: needs 'group: NAME' and a 'params:' mapping")
        for name, entry in params.items():
            if not isinstance(name, str) or not _NAME_RE.match(name):
                raise ConfigError(f"{path}: bad parameter name {name!r} (A-Z0-9_, <= 16 chars)")
            if name in specs:
                raise ConfigError(f"{path}: parameter {name} already declared in group {specs[name].group}")
            if not isinstance(entry, dict):
                raise ConfigError(f"{path}: {name} must be a mapping")
            missing = {"default", "min", "max", "unit", "description"} - set(entry)
            if missing:
                raise ConfigError(f"{path}: {name} lacks {sorted(missing)}")
            extra = set(entry) - _SPEC_KEYS
            if extra:
                raise ConfigError(f"{path}: {name} has unknown keys {sorted(extra)}")
            try:
                lo, hi, d = float(entry["min"]), float(entry["max"]), float(entry["default"])
            except (TypeError, ValueError) as exc:
                raise ConfigError(f"{path}: {name}: default/min/max must be numbers") from exc
            enum = entry.get("values") or {}
            spec = ParamSpec(name=name, group=group, default=f32(d), min=lo, max=hi,
                             unit=str(entry["unit"]), description=str(entry["description"]).strip(),
                             type=str(entry.get("type", "float")),
                             values=tuple(sorted((int(k), str(v)) for k, v in enum.items())),
                             check_expr=str(entry.get("check", "")).strip(),
                             reboot=entry.get("reboot_required", False))
            if not isinstance(spec.reboot, bool):
                raise ConfigError(f"{path}: {name}: reboot_required must be true or false")
            if spec.check_expr:
                try:
                    Constraint(spec.check_expr)
                except ValueError as exc:
                    raise ConfigError(f"{path}: {name}: check: {exc}") from exc
            if spec.type not in ("float", "int"):
                raise ConfigError(f"{path}: {name}: type must be float or int")
            if not spec.description:
                raise ConfigError(f"{path}: {name}: empty description")
            try:
                spec.check(spec.default)
            except ParamError as exc:
                raise ConfigError(f"{path}: default out of range: {exc}") from exc
            specs[name] = spec
    return specs


class ParamStore:
    """Declared parameters with their current values.

    Indices (for PARAM_VALUE.param_index) are the sorted order of the names, stable for a
    given schema. Listeners registered with :meth:`on_change` are called after a value is
    accepted (live effect); the values file is rewritten atomically on every accepted set
    when ``persist`` is on.
    """

    def __init__(self, specs: dict[str, ParamSpec], values_path: Path | None = None, persist: bool = True,
                 context: dict[str, float] | None = None):
        self.specs = dict(sorted(specs.items()))
        self.context = dict(context or {})
        self._checks = [(n, Constraint(s.check_expr)) for n, s in self.specs.items() if s.check_expr]
        #: What loading the values file refused, one line each (file, name, why; default used).
        self.load_problems: list[str] = []
        self._names = list(self.specs)
        self._index = {n: i for i, n in enumerate(self._names)}
        self._values = {n: s.default for n, s in self.specs.items()}
        self.values_path = Path(values_path) if values_path is not None else None
        self.persist = persist and self.values_path is not None
        self._listeners: list[Callable[[str, float], None]] = []
        #: Generation of the values: +1 per accepted change (the coalesced writer's clock).
        self.change_gen = 0
        #: Held while the values change and while the coalesced writer copies them.
        self.lock = threading.Lock()
        #: The :class:`autopilot.params.writer.CoalescedWriter` (None: every set writes at once).
        self.writer = None
        if self.values_path is not None:
            remove_stale_temp_files(self.values_path)
            if self.values_path.exists():
                self._load_values(self.values_path)

    def __getstate__(self) -> dict:
        """A copy (copy.deepcopy, pickle) gets its own lock and no writer thread."""
        state = self.__dict__.copy()
        state["lock"] = None
        state["writer"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.lock = threading.Lock()

    @classmethod
    def load(cls, values_path=DEFAULT_VALUES_PATH, schema_dir=SCHEMA_DIR, persist: bool = True,
             context: dict[str, float] | None = None) -> ParamStore:
        return cls(load_schema(schema_dir), values_path, persist, context)

    def _load_values(self, path: Path) -> None:
        raw = load_yaml_file(path)
        for name, value in raw.items():
            if name not in self.specs:
                self.load_problems.append(f"{path}: unknown parameter {name!r} ignored")
                continue
            try:
                self._values[name] = self.specs[name].check(value)
            except ParamError as exc:
                self.load_problems.append(f"{path}: {exc}; default {self.specs[name].default:g} used")
            except Exception as exc:  # noqa: BLE001 - whatever a value can raise, it is not used
                self.load_problems.append(f"{path}: {name}: unusable value ({type(exc).__name__}); "
                                          f"default {self.specs[name].default:g} used")
        for name, why in self._failed_checks(self._values):
            self._values[name] = self.specs[name].default
            self.load_problems.append(f"{path}: {why}; default {self.specs[name].default:g} used")
        for _name, why in self._failed_checks(self._values):  # defaults that fail (schema error)
            raise ConfigError(f"{path}: {why} with the default values")

    def _failed_checks(self, values: dict[str, float]) -> list[tuple[str, str]]:
        """(name, why) for every cross-constraint the values break, where it can be evaluated."""
        env = {**values, **self.context}
        out = []
        for name, c in self._checks:
            if c.names <= env.keys() and not c.holds(env):
                out.append((name, f"{name}: {c.text} does not hold ({c.describe(env)})"))
        return out

    # --- access ---------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._names)

    def __contains__(self, name: str) -> bool:
        return name in self.specs

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def get(self, name: str) -> float:
        if name not in self._values:
            raise ParamError(f"unknown parameter {name!r}")
        return self._values[name]

    def names(self) -> list[str]:
        return list(self._names)

    def index(self, name: str) -> int:
        if name not in self._index:
            raise ParamError(f"unknown parameter {name!r}")
        return self._index[name]

    def name_at(self, index: int) -> str:
        if not 0 <= index < len(self._names):
            raise ParamError(f"parameter index {index} out of range [0, {len(self._names) - 1}]")
        return self._names[index]

    def snapshot(self) -> dict[str, float]:
        return dict(self._values)

    def on_change(self, fn: Callable[[str, float], None]) -> None:
        self._listeners.append(fn)

    # --- change -----------------------------------------------------------------------------
    def set(self, name: str, value) -> float:
        """Check, store, persist and announce; returns the stored float32 value.

        Raises :class:`ParamError` (nothing changed, nothing written) for an unknown name
        or a bad value.
        """
        if name not in self.specs:
            raise ParamError(f"unknown parameter {name!r}")
        v = self.specs[name].check(value)
        old = self._values[name]
        if v == old:
            return v
        if self._checks:
            failed = self._failed_checks({**self._values, name: v})
            if failed:
                raise ParamError(failed[0][1])
        with self.lock:
            self._values[name] = v
            self.change_gen += 1
        if self.persist and self.writer is not None:
            self.writer.request()  # written off the loop, coalesced (autopilot.params.writer)
        elif self.persist:
            try:
                self.save(self.values_path)
            except OSError as exc:
                with self.lock:
                    self._values[name] = old
                    self.change_gen -= 1
                raise ParamError(f"{name}: could not persist to {self.values_path}: {exc}") from exc
        for fn in self._listeners:
            fn(name, v)
        return v

    def non_default(self) -> dict[str, float]:
        return {n: v for n, v in self._values.items() if v != self.specs[n].default}

    def save(self, path) -> None:
        """Atomically write the non-default values as a ``NAME: value`` YAML mapping."""
        atomic_write_text(Path(path), self.render(self._values))

    def render(self, values: dict[str, float]) -> str:
        """The values file's text for ``values`` (their non-default entries)."""
        changed = {n: v for n, v in values.items() if v != self.specs[n].default}
        body = yaml.dump(changed, Dumper=_Dumper, sort_keys=True, default_flow_style=False)
        return ("# Navig8 autopilot parameter values (overrides of params/schema defaults).\n"
                "# Written atomically by the autopilot on every accepted PARAM_SET.\n" + body)

    def write_values(self, values: dict[str, float]) -> None:
        """Atomically write ``values`` (a snapshot) to the values file (the coalesced writer's call)."""
        atomic_write_text(self.values_path, self.render(values))

    def attach_writer(self, writer) -> None:
        """Persist through ``writer`` (:class:`autopilot.params.writer.CoalescedWriter`) from now on."""
        self.writer = writer


class Constraint:
    """A cross-constraint ``A < B`` (or ``<=``, ``>``, ``>=``) over names, numbers and + - * /.

    Parsed once with :mod:`ast` and evaluated by walking the tree: nothing but names, numbers,
    the four operators, unary minus and one comparison chain is accepted, so a schema file
    can never run code.
    """

    _BIN = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv}
    _CMP = {ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt, ast.GtE: operator.ge}

    def __init__(self, text: str):
        self.text = text
        try:
            tree = ast.parse(text, mode="eval").body
        except SyntaxError as exc:
            raise ValueError(f"not an expression: {text!r}") from exc
        if not isinstance(tree, ast.Compare) or not all(type(op) in self._CMP for op in tree.ops):
            raise ValueError(f"needs a comparison (<, <=, >, >=): {text!r}")
        self._tree = tree
        self.names: set[str] = set()
        for node in [tree.left, *tree.comparators]:
            self._validate(node)

    def _validate(self, node) -> None:
        if isinstance(node, ast.Name):
            self.names.add(node.id)
        elif isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
                and not isinstance(node.value, bool):
            pass
        elif isinstance(node, ast.BinOp) and type(node.op) in self._BIN:
            self._validate(node.left)
            self._validate(node.right)
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            self._validate(node.operand)
        else:
            raise ValueError(f"unsupported term {ast.unparse(node)!r} in {self.text!r}")

    def _value(self, node, env) -> float:
        if isinstance(node, ast.Name):
            return float(env[node.id])
        if isinstance(node, ast.Constant):
            return float(node.value)
        if isinstance(node, ast.UnaryOp):
            return -self._value(node.operand, env)
        return self._BIN[type(node.op)](self._value(node.left, env), self._value(node.right, env))

    def holds(self, env: dict[str, float]) -> bool:
        terms = [self._value(n, env) for n in [self._tree.left, *self._tree.comparators]]
        return all(self._CMP[type(op)](a, b) for op, a, b in zip(self._tree.ops, terms, terms[1:]))

    def describe(self, env: dict[str, float]) -> str:
        return ", ".join(f"{n} = {env[n]:g}" for n in sorted(self.names))


def remove_stale_temp_files(path: Path) -> list[Path]:
    """Delete the temporary files an interrupted :func:`atomic_write_text` of ``path`` left."""
    path = Path(path)
    removed = []
    if path.parent.is_dir():
        for tmp in path.parent.glob(f".{path.name}.*.tmp"):
            try:
                tmp.unlink()
                removed.append(tmp)
            except OSError:
                pass
    return removed


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that a crash leaves either the old or the new file.

    The new file gets the old one's permission bits (a new one: 0644 less the umask), not the
    0600 of :func:`tempfile.mkstemp`.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        mode = path.stat().st_mode & 0o7777
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, mode)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    dfd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)
