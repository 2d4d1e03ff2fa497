"""Jobs that misbehave on purpose, for the execution layer's retry tests (importable by workers)."""

from __future__ import annotations

import os
from pathlib import Path


def square(x: int) -> int:
    return x * x


def raise_always(x: int) -> int:
    raise RuntimeError(f"job {x} always fails")


def raise_once(marker: str) -> str:
    """Raises on the first attempt (creates ``marker``), succeeds on the retry."""
    p = Path(marker)
    if not p.exists():
        p.write_text("1")
        raise RuntimeError("first attempt fails")
    return "second attempt ok"


def exit_worker_once(marker: str) -> str:
    """Kills its worker process on the first attempt, succeeds on the retry."""
    p = Path(marker)
    if not p.exists():
        p.write_text("1")
        os._exit(3)
    return "survived"


def exit_worker_always(counter: str) -> str:
    """Kills its worker process every time, after appending a line to ``counter``."""
    with open(counter, "a") as f:
        f.write("run\n")
    os._exit(3)


def dispatch(job: tuple[str, object]):
    """Run job = (name of one of the functions above, its argument)."""
    name, arg = job
    return {"square": square, "raise_always": raise_always, "raise_once": raise_once,
            "exit_worker_once": exit_worker_once, "exit_worker_always": exit_worker_always}[name](arg)
