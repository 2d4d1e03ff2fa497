"""The autopilot loop's STATUSTEXT reports of the estimator's fusion horizon, stale fixes, caught
faults and the controller (design.md §5.1, §5.2)."""

from __future__ import annotations

from types import SimpleNamespace as NS

from autopilot.loop import Lockstep


class _Outbox:
    """Collects STATUSTEXTs, chunks (same non-zero ``id``) joined."""

    def __init__(self):
        self.texts: list[str] = []
        self._last_id = 0

    def send(self, msg, peer=None):
        text = msg.text if isinstance(msg.text, str) else msg.text.decode()
        text = text.rstrip("\x00")
        if msg.id and msg.id == self._last_id and msg.chunk_seq > 0:
            self.texts[-1] += text
        else:
            self.texts.append(text)
        self._last_id = msg.id


def _loop(**core):
    lp = Lockstep()
    lp.outbox = _Outbox()
    lp.core = NS(**core)
    lp.vehicle = NS(armed=True)
    return lp


def _status(horizon_s=0.02, fix_stale=0, starved_fix=False, faults=0):
    return NS(horizon_s=horizon_s, fix_stale=fix_stale, starved_fix=starved_fix, faults=faults)


def test_horizon_growth_is_reported_once_per_growth_and_the_start_value_not_at_all():
    lp = _loop()
    lp._report_fusion(_status())
    lp._report_fusion(_status())
    assert lp.outbox.texts == []
    lp._report_fusion(_status(horizon_s=0.1, fix_stale=5))
    lp._report_fusion(_status(horizon_s=0.1, fix_stale=5))
    assert len(lp.outbox.texts[0]) <= 50
    assert lp.outbox.texts == ["EKF horizon grown to 100 ms (sensor delay)"]


def test_fixes_older_than_the_horizon_that_starve_the_filter_are_reported_once():
    lp = _loop()
    lp._report_fusion(_status())
    for n in range(1, 60):
        lp._report_fusion(_status(fix_stale=n, starved_fix=n > 50))
    assert lp.outbox.texts == ["EKF: 51 fixes older than 20 ms horizon"]


def test_a_caught_estimator_fault_is_reported_once_with_its_exception():
    lp = _loop(ekf=NS(health=lambda: NS(fault="ZeroDivisionError: float division by zero")))
    lp._report_fusion(_status())
    lp._report_fusion(_status(faults=1))
    lp._report_fusion(_status(faults=2))
    assert lp.outbox.texts == ["Estimator fault caught: ZeroDivisionError: float division by zero"]


def test_the_controller_failing_and_back_are_reported():
    lp = _loop(controller_ok=False, tracking="roll error", control_fault="")
    lp._report_control()
    lp.core.controller_ok, lp.core.tracking = True, ""
    lp._report_control()
    lp.core.controller_ok, lp.core.control_fault = False, "ZeroDivisionError: float division by zero"
    lp._report_control()
    assert lp.outbox.texts == ["Controller failing: roll error", "Controller ok again",
                               "Controller failing: command held (ZeroDivisionError: float division by zero)"]
    assert all(len(t) <= 50 for t in lp.outbox.texts[:2])        # one STATUSTEXT each, not chunks
