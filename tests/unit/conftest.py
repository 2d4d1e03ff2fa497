"""Unit tests start no processes: anything that does belongs in tests/e2e/ (marked ``e2e``)."""

from __future__ import annotations

import subprocess

import pytest


class _NoProcesses(subprocess.Popen):
    def __init__(self, *args, **kwargs):
        raise AssertionError("a unit test started a process: move it to tests/e2e/")


@pytest.fixture(autouse=True)
def _no_processes(monkeypatch):
    monkeypatch.setattr(subprocess, "Popen", _NoProcesses)
