"""The values file written off the control loop, coalesced (design.md §6.2, §6.3).

A :class:`ParamStore` with a :class:`CoalescedWriter` attached applies an accepted set at once
(the value and its listeners: live effect) and only *asks* for the values file to be written.
The writer, one daemon thread, writes the whole current set of non-default values with the
store's atomic write (temporary file, fsync, rename, fsync of the directory), at most once per
``period_s``: a set after a quiet period is written at once, a burst is coalesced into one
write per period with the last value per name. The loop never waits on the disk.

Each accepted change has a generation number (:attr:`ParamStore.change_gen`). The writer says
which generation is on disk (:attr:`written_gen`) and which it has tried (:attr:`settled_gen`,
with :attr:`error` if that write failed); the parameter service sends the PARAM_VALUE echo of a
change only once its generation is settled, so what a ground station saw acknowledged is on
disk (a failed write is said in a STATUSTEXT with the echo, and retried next period). A
``kill -9`` therefore loses only changes not yet acknowledged: those accepted in the last
``period_s`` plus the write's own time.
"""

from __future__ import annotations

import threading
import time

__all__ = ["CoalescedWriter", "WRITE_PERIOD_S"]

#: Shortest time between two writes of the values file [s wall].
WRITE_PERIOD_S = 0.1


class CoalescedWriter:
    """The background writer of one store's values file (module doc).

    Parameters
    ----------
    store : the :class:`~autopilot.params.store.ParamStore` (its ``values_path``, ``lock``,
        ``change_gen`` and :meth:`~autopilot.params.store.ParamStore.render` are used).
    period_s : the shortest time between two writes.
    """

    def __init__(self, store, period_s: float = WRITE_PERIOD_S):
        self.store = store
        self.period_s = float(period_s)
        self.written_gen = store.change_gen  #: the last generation durably on disk
        self.settled_gen = store.change_gen  #: the last generation a write attempt covered
        self.error: str | None = None  #: why the last write failed (None: it succeeded)
        self.writes = 0
        self._wake = threading.Event()
        self._stop = False
        self._io = threading.Lock()  # one write at a time (the thread, or flush at close)
        self._last_write = -float("inf")
        self._thread = threading.Thread(target=self._run, name="param-writer", daemon=True)
        self._thread.start()

    def request(self) -> None:
        """A change was accepted: write it soon (never blocks)."""
        self._wake.set()

    @property
    def pending(self) -> bool:
        """True while an accepted change is not yet settled."""
        return self.settled_gen < self.store.change_gen

    def _run(self) -> None:
        while True:
            self._wake.wait()
            if self._stop:
                return
            wait = self._last_write + self.period_s - time.monotonic()
            if wait > 0:
                time.sleep(wait)  # coalesce: what arrives meanwhile goes into this write
            self._wake.clear()
            if self._stop:
                return
            if not self._write_once() and not self._stop:
                self._wake.set()  # failed: retry after the period

    def _write_once(self) -> bool:
        with self._io:
            store = self.store
            with store.lock:
                gen = store.change_gen
                values = dict(store.snapshot())
            if gen <= self.settled_gen and self.error is None:
                return True
            try:
                store.write_values(values)
            except OSError as exc:
                self.error = f"could not persist to {store.values_path}: {exc}"
                ok = False
            else:
                self.error = None
                self.written_gen = max(self.written_gen, gen)
                self.writes += 1
                ok = True
            self.settled_gen = max(self.settled_gen, gen)
            self._last_write = time.monotonic()
            return ok

    def flush(self) -> bool:
        """Write what is pending now, in the caller's thread (at shutdown); True if on disk."""
        if self.pending or self.error is not None:
            return self._write_once()
        return True

    def close(self) -> None:
        """Stop the thread, writing what is pending first."""
        self.flush()
        self._stop = True
        self._wake.set()
        self._thread.join(timeout=5.0)
