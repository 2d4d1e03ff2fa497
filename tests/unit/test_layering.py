"""Layering rules from the import graph (design.md §8).

The graph is built from the source, not from a list of files: every ``import`` and
``from ... import`` statement of every module under ``autopilot/``, ``sitl/`` and
``gcs_scripts/`` (top-level or inside a function: an import inside a function does not hide a
cycle here) becomes an edge from the importing module to each imported project module. On it:

* no import cycle, of any length (Tarjan's strongly connected components);
* ``autopilot`` never imports ``sitl`` or ``gcs_scripts`` (the flight software stands alone);
* ``sitl`` imports nothing of ``autopilot`` beyond the shared vehicle model
  (``autopilot.model``) and the simulator-link codec (``autopilot.mavlink.hil_codec`` and the
  MAVLink 2 framer it is built on, and the shared socket policy ``autopilot.mavlink.sockets``:
  loopback by default, design.md §6.3), so the plant and the flight software share only what
  they exchange.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = next(p for p in Path(__file__).resolve().parents if (p / "pyproject.toml").exists())
PACKAGES = ("autopilot", "sitl", "gcs_scripts")
#: What ``sitl`` may import of ``autopilot`` (a module or a package prefix).
SITL_MAY_IMPORT = ("autopilot.model", "autopilot.mavlink.hil_codec", "autopilot.mavlink.framing",
                   "autopilot.mavlink.sockets")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The project module ``name`` refers to: itself, or its longest prefix that is a module."""
    parts = name.split(".")
    while parts:
        cand = ".".join(parts)
        if cand in modules:
            return cand
        parts.pop()
    return None


def _imports(mod: str, path: Path, modules: dict[str, Path]) -> set[str]:
    is_pkg = path.name == "__init__.py"
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = mod.split(".") if is_pkg else mod.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            # ``from pkg import sub`` may name a submodule: the edge goes to it if it is one
            names = [f"{prefix}.{a.name}" for a in node.names] + [prefix]
        for n in names:
            target = _resolve(n, modules)
            if target is not None and target != mod:
                out.add(target)
    # ``from pkg import sub`` adds both pkg and pkg.sub; importing a package's own parent
    # package is not a cycle of the code (it runs pkg/__init__ first), so drop ancestors
    return {t for t in out if not mod.startswith(t + ".")}


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    modules = _modules()
    assert len(modules) > 60, "the import graph found too few modules"
    return {m: _imports(m, p, modules) for m, p in modules.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, it = work[-1]
            nxt = next(it, None)
            if nxt is not None:
                if nxt not in index:
                    index[nxt] = low[nxt] = counter
                    counter += 1
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(sorted(graph.get(nxt, ())))))
                elif nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == node:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_there_is_no_import_cycle(graph):
    assert _cycles(graph) == []


def test_autopilot_imports_neither_sitl_nor_gcs_scripts(graph):
    bad = {m: sorted(t for t in ts if t.split(".")[0] in ("sitl", "gcs_scripts"))
           for m, ts in graph.items() if m.split(".")[0] == "autopilot"}
    assert {m: t for m, t in bad.items() if t} == {}


def test_sitl_imports_only_the_model_and_the_hil_codec_of_autopilot(graph):
    def allowed(t: str) -> bool:
        return any(t == a or t.startswith(a + ".") for a in SITL_MAY_IMPORT) or t in ("autopilot",
                                                                                    "autopilot.mavlink")
    bad = {m: sorted(t for t in ts if t.split(".")[0] == "autopilot" and not allowed(t))
           for m, ts in graph.items() if m.split(".")[0] == "sitl"}
    assert {m: t for m, t in bad.items() if t} == {}
    assert not any(t.split(".")[0] == "gcs_scripts" for m, ts in graph.items() if m.startswith("sitl")
                   for t in ts)


def test_no_module_hides_an_import_in_a_string():
    """``importlib.import_module("sitl...")`` / ``__import__`` would slip past the graph."""
    pattern = re.compile(r"""(import_module|__import__)\(\s*["'](autopilot|sitl|gcs_scripts)""")
    assert [m for m, p in _modules().items() if pattern.search(p.read_text())] == []


def test_the_layout_has_few_modules_at_the_top_of_each_package():
    """Role sub-packages, not flat folders: at most 8 modules directly in autopilot/, 10 in
    gcs_scripts/, and the tests split into unit/ and e2e/ with at most 10 files beside them."""
    def count(folder: str) -> int:
        return len(list((ROOT / folder).glob("*.py")))
    assert count("autopilot") <= 8
    assert count("gcs_scripts") <= 10
    assert count("tests") <= 10
    assert (ROOT / "tests" / "unit").is_dir() and (ROOT / "tests" / "e2e").is_dir()
