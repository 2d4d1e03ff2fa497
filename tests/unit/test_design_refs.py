"""The design reference is inside the repository and every citation of it resolves.

* every ``design.md §N.M`` (or ``design.md §N.M``) cited in the code and the docs names a
  numbered heading of ``docs/design.md``;
* every heading of ``docs/design.md`` carries a stable ``<a id="sN.M"></a>`` anchor on the
  line right before it, and the anchors are unique;
* code and the design reference cite no issue numbers (say what the code does instead);
  references into other projects' trackers (``owner/repo#N``, "QGroundControl issue ...")
  are allowed.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest


def _repo_root() -> Path:
    """The directory holding pyproject.toml, walking up from this file (tests may move)."""
    for parent in Path(__file__).resolve().parents:
        if (parent / "pyproject.toml").is_file():
            return parent
    raise RuntimeError("no pyproject.toml above " + str(Path(__file__).resolve()))


ROOT = _repo_root()
DESIGN = ROOT / "docs" / "design.md"
THIS_FILE = Path(__file__).resolve()

#: where citations are looked for (directories are searched recursively)
CITING_PLACES = ("autopilot", "sitl", "gcs_scripts", "tests", "bench", "docs", "README.md")
#: where issue numbers must not appear (Python files)
CODE_DIRS = ("autopilot", "sitl", "gcs_scripts", "bench", "tests")
SKIP_DIRS = {".git", ".venv", "venv", "env", "__pycache__", "node_modules", ".pytest_cache",
             ".ruff_cache", "build", "dist", "out"}

_NUM = r"\d+(?:\.\d+)*"
#: "design.md §4.2", "design.md §3.4-§3.6", "design.md §3.2-3.4", "design.md §4, §5 and §6.1"
CITATION = re.compile(
    rf"\bdesign(?:\.md)?\s*§\s*(?P<list>{_NUM}(?:\s*(?:[-–]\s*§?|(?:,|and|/)\s*§)\s*{_NUM})*)",
    re.IGNORECASE)
HEADING = re.compile(r"^(?P<hashes>#{1,6})\s+(?P<text>.*?)\s*$")
NUMBERED = re.compile(rf"^(?P<num>{_NUM})\.?\s+\S")
ANCHOR = re.compile(r'^<a id="(?P<id>[^"]+)"></a>\s*$')

ISSUE_WORD = re.compile(r"\b[Ii]ssues?\s+#?\d+")
ISSUE_PAREN = re.compile(r"\(#\d+\)")
EXTERNAL_PROJECTS = ("filterpy", "QGroundControl", "PX4", "ArduPilot", "MAVSDK", "pymavlink",
                     "MAVProxy")
#: "QGroundControl issue #13472", "PX4's issue 123": the tracker of another project
EXTERNAL_ISSUE = re.compile(
    r"\b(?:" + "|".join(EXTERNAL_PROJECTS) + r")(?:'s)?\s+[Ii]ssues?\s+#?\d+")
#: "rlabbe/filterpy#188": a repository-qualified reference
QUALIFIED_REF = re.compile(r"[\w.-]+/[\w.-]+#\d+")


def _walk(place: str, suffixes: tuple[str, ...]):
    path = ROOT / place
    if path.is_file():
        if path.suffix in suffixes:
            yield path
        return
    if not path.is_dir():
        return
    for f in sorted(path.rglob("*")):
        rel = f.relative_to(ROOT).parts
        if any(part in SKIP_DIRS or part.startswith(".venv") for part in rel[:-1]):
            continue
        if f.is_file() and f.suffix in suffixes:
            yield f


def _headings(text: str) -> list[tuple[int, int, str]]:
    """(line index, level, text) of every Markdown heading outside fenced code blocks."""
    out, fenced = [], False
    for i, line in enumerate(text.splitlines()):
        if line.lstrip().startswith(("```", "~~~")):
            fenced = not fenced
            continue
        if fenced:
            continue
        m = HEADING.match(line)
        if m:
            out.append((i, len(m.group("hashes")), m.group("text")))
    return out


def _design_sections() -> dict[str, str]:
    """Section number -> heading text, for the numbered headings of docs/design.md."""
    sections = {}
    for _, level, text in _headings(DESIGN.read_text(encoding="utf-8")):
        m = NUMBERED.match(text)
        if level >= 2 and m:
            sections[m.group("num")] = text
    return sections


def _cited_numbers(group: str) -> list[str]:
    return re.findall(_NUM, group)


def _citations():
    """(file, line number, cited section) of every design citation in the citing places."""
    for place in CITING_PLACES:
        for f in _walk(place, (".py", ".md")):
            if f.resolve() == THIS_FILE:
                continue
            for n, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
                for m in CITATION.finditer(line):
                    for num in _cited_numbers(m.group("list")):
                        yield f.relative_to(ROOT), n, num


def _issue_refs(text: str) -> list[tuple[int, str]]:
    hits = []
    for n, line in enumerate(text.splitlines(), 1):
        scrubbed = QUALIFIED_REF.sub("", EXTERNAL_ISSUE.sub("", line))
        for pattern in (ISSUE_WORD, ISSUE_PAREN):
            for m in pattern.finditer(scrubbed):
                hits.append((n, m.group(0)))
    return hits


# --- the reference itself -------------------------------------------------------------------

def test_design_reference_exists_with_the_sections_the_code_cites():
    assert DESIGN.is_file(), "docs/design.md is missing"
    sections = _design_sections()
    required = ["1", "2", "3", "4", "5", "6", "7", "8", "9", "6.1", "6.2"]
    required += [f"3.{i}" for i in range(1, 7)] + [f"4.{i}" for i in range(1, 8)]
    missing = [s for s in required if s not in sections]
    assert not missing, f"docs/design.md lacks the sections {missing}"


def test_every_heading_has_a_stable_anchor_right_before_it():
    lines = DESIGN.read_text(encoding="utf-8").splitlines()
    problems = []
    for i, level, text in _headings("\n".join(lines)):
        if level == 1:
            continue  # the title
        m = NUMBERED.match(text)
        if not m:
            problems.append(f"line {i + 1}: heading {text!r} has no section number")
            continue
        want = f"s{m.group('num')}"
        prev = ANCHOR.match(lines[i - 1]) if i > 0 else None
        if not prev or prev.group("id") != want:
            problems.append(f'line {i + 1}: {text!r} needs <a id="{want}"></a> on the line before')
    assert not problems, "\n".join(problems)


def test_anchors_and_section_numbers_are_unique():
    text = DESIGN.read_text(encoding="utf-8")
    ids = [m.group("id") for line in text.splitlines() if (m := ANCHOR.match(line))]
    dup_ids = sorted({i for i in ids if ids.count(i) > 1})
    assert not dup_ids, f"duplicate anchors in docs/design.md: {dup_ids}"
    nums = [NUMBERED.match(t).group("num") for _, lvl, t in _headings(text)
            if lvl >= 2 and NUMBERED.match(t)]
    dup_nums = sorted({n for n in nums if nums.count(n) > 1})
    assert not dup_nums, f"duplicate section numbers in docs/design.md: {dup_nums}"
    assert len(_design_sections()) == len(ids), "every numbered heading has exactly one anchor"


def test_the_design_reference_cites_no_issue_numbers():
    hits = _issue_refs(DESIGN.read_text(encoding="utf-8"))
    assert not hits, f"issue numbers in docs/design.md: {hits}"


@pytest.mark.parametrize("line, expected", [
    ("see design.md §4.2 for the law", ["4.2"]),
    ("(design.md §3.4-§3.6, §6.1)", ["3.4", "3.6", "6.1"]),
    ("design.md §3.2-3.4.", ["3.2", "3.4"]),
    ("design.md §4, §5 and §6.1", ["4", "5", "6.1"]),
    ("design.md §6.2, 100 Hz", ["6.2"]),
])
def test_citation_pattern(line, expected):
    got = [num for m in CITATION.finditer(line) for num in _cited_numbers(m.group("list"))]
    assert got == expected


@pytest.mark.parametrize("line, flagged", [
    ("as issue 4 asks", True),
    ("the schema (issues 3 and 5)", True),
    ("fixed in (#12)", True),
    ("stale SI in filterpy 1.4.5 (rlabbe/filterpy#188)", False),
    ("QGroundControl issue #13472 describes it", False),
    ("def test_result_json_has_the_issue_schema():", False),
])
def test_issue_pattern(line, flagged):
    assert bool(_issue_refs(line)) is flagged


# --- the repository against it ----------------------------------------------------------------

def test_every_design_citation_resolves_to_a_heading():
    sections = _design_sections()
    citations = list(_citations())
    assert citations, "no design citations found: is the search looking in the right places?"
    bad = [f"{f}:{n}: §{num}" for f, n, num in citations if num not in sections]
    assert not bad, "citations with no heading in docs/design.md:\n" + "\n".join(bad)


def test_code_cites_no_issue_numbers():
    bad = []
    for place in CODE_DIRS:
        for f in _walk(place, (".py",)):
            if f.resolve() == THIS_FILE:
                continue
            for n, hit in _issue_refs(f.read_text(encoding="utf-8")):
                bad.append(f"{f.relative_to(ROOT)}:{n}: {hit!r}")
    assert not bad, ("issue numbers in code (say what the code does instead):\n"
                     + "\n".join(bad))
