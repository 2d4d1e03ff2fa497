"""Shared fixtures: the autopilot and the plant as real processes, always stopped afterwards."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from e2e_util import AutopilotSitl


@pytest.fixture
def start_pair(tmp_path):
    """Factory: ``start_pair(params={...}, autopilot_args=[...], sitl_args=[...], relay=False)``.

    Writes ``params`` to a private values file in ``tmp_path`` (``tmp_path/<name>``), starts
    ``python -m autopilot`` and ``python -m sitl`` on free ports and returns the started
    :class:`e2e_util.AutopilotSitl`. Every pair is stopped when the test ends, however it
    ends; the processes' last output is printed (pytest shows it when the test failed).
    """
    pairs: list[AutopilotSitl] = []

    def start(params: dict[str, float] | None = None, *, autopilot_args=(), sitl_args=(), relay=False,
              name: str = "autopilot.yaml") -> AutopilotSitl:
        path = tmp_path / name
        path.write_text(yaml.safe_dump({k: float(v) for k, v in (params or {}).items()}))
        pair = AutopilotSitl(path, autopilot_args=autopilot_args, sitl_args=sitl_args, relay=relay)
        pairs.append(pair)
        return pair.start()

    yield start
    for pair in pairs:
        pair.stop()
        print(pair.tails())


_E2E_DIR = Path(__file__).resolve().parent / "e2e"


def pytest_collection_modifyitems(config, items):
    """Every test under tests/e2e/ (they start the real processes) carries the ``e2e`` marker, so
    ``-m "not e2e"`` is the unit suite; tests/unit/conftest.py refuses processes there."""
    e2e, unit = [], []
    for item in items:
        if _E2E_DIR in Path(item.path).resolve().parents:
            item.add_marker(pytest.mark.e2e)
            e2e.append(item)
        else:
            unit.append(item)
    # Interleave the two kinds (an e2e test, then a share of the unit tests, ...): with -n 2 each
    # worker then runs one set of processes beside single-process work, rather than both workers
    # starting two pairs of processes at once on a 2-core machine, and the run is shorter.
    if e2e and unit:
        share = len(unit) / len(e2e)
        order, u = [], 0
        for k, item in enumerate(e2e, start=1):
            order.append(item)
            nxt = round(k * share)
            order.extend(unit[u:nxt])
            u = nxt
        order.extend(unit[u:])
        items[:] = order
