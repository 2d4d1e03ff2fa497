"""MAVSDK's Failure plugin against ``navig8 sim`` (design.md §3.9, §5.4; docs/mavlink.md).

A flight card: connect on the API port of a free PX4 instance; an inject is refused while
SYS_FAILURE_EN = 0; set it to 1; take off to 2.5 m; inject a stuck tail motor (FAILURE_UNIT
SYSTEM_MOTOR, instance 2) while hovering; the autopilot says so (STATUSTEXT: the injection, then
its own detection) and the vehicle holds its altitude within 0.5 m for the next 10 s.
"""

from __future__ import annotations

import asyncio
import math
import os
import signal
import subprocess
import sys

import pytest

from gcs_scripts.flight.processes import free_px4_instance
from tests.e2e.test_real_clients import first

pytestmark = pytest.mark.e2e

#: Wall-clock budget of the whole flight card [s] (paced at 2x: about 40 s of flying).
TOTAL_S = 180.0
ALT_M = 2.5


async def failure_card(api_port: int) -> dict:
    from mavsdk.asyncio import Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.failure import FailureAsync, FailureError, FailureType, FailureUnit
    from mavsdk.asyncio.plugins.param import ParamAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.component_type import ComponentType

    seen: dict = {"texts": []}
    async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as m:
        await m.add_any_connection(f"udpin://0.0.0.0:{api_port}")
        system = await m.first_autopilot(timeout_s=30.0)
        assert system is not None, "MAVSDK found no autopilot"
        tel, action = TelemetryAsync(system), ActionAsync(system)
        param, failure = ParamAsync(system), FailureAsync(system)

        async def collect():
            async for st in tel.subscribe_status_text():
                seen["texts"].append(st.text)

        texts = asyncio.ensure_future(collect())
        try:
            await failure.inject(FailureUnit.SYSTEM_MOTOR, FailureType.STUCK, 2)
            seen["refused"] = None
        except FailureError as exc:
            seen["refused"] = str(exc)
        await param.set_param_float("SYS_FAILURE_EN", 1.0)
        await first(tel.subscribe_health(), lambda h: h.is_armable and h.is_local_position_ok, "armable")
        await action.set_takeoff_altitude(ALT_M)
        await action.arm()
        await action.takeoff()
        await first(tel.subscribe_position(), lambda p: abs(p.relative_altitude_m - ALT_M) < 0.1,
                    f"relative altitude {ALT_M} m")
        await asyncio.sleep(2.0)   # settled in the hover (wall time, paced: 4 s of vehicle time)
        await failure.inject(FailureUnit.SYSTEM_MOTOR, FailureType.STUCK, 2)
        alts, t0 = [], None
        async for p in tel.subscribe_position():
            now = asyncio.get_running_loop().time()
            t0 = now if t0 is None else t0
            alts.append(p.relative_altitude_m)
            if now - t0 >= 10.0 / 2.0:   # 10 s of vehicle time at 2x
                break
        seen["alts"] = alts
        texts.cancel()
    return seen


def test_mavsdk_failure_plugin_refused_without_sys_failure_en_then_a_stuck_tail_is_flown_at_2_5_m(tmp_path):
    pytest.importorskip("mavsdk.asyncio", reason="the mavsdk 4.x package (pip install 'navig8-sitl[test]')")
    n = free_px4_instance()
    proc = subprocess.Popen(
        [sys.executable, "-m", "gcs_scripts.navig8", "sim", "--speed", "2", "--instance", str(n),
         "--params", str(tmp_path / "autopilot.yaml")],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        seen = asyncio.run(asyncio.wait_for(failure_card(14540 + n), TOTAL_S))
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
        try:
            out, _ = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, _ = proc.communicate(timeout=10)
        print(out[-4000:])
    assert seen["refused"] is not None, "the inject was accepted with SYS_FAILURE_EN = 0"
    print("refused:", seen["refused"])
    assert "SYS_FAILURE_EN: 1.0" in (tmp_path / "autopilot.yaml").read_text()
    texts = seen["texts"]
    assert any(t.startswith("Failure injected: motor 2 stuck") for t in texts), texts
    assert "Motor 2 failure: stuck, flying on its pitch" in texts, texts
    alts = seen["alts"]
    assert len(alts) > 20 and all(math.isfinite(a) for a in alts)
    assert max(abs(a - ALT_M) for a in alts) < 0.5, (min(alts), max(alts))
    assert "failure injected: motor:2=stuck" in out
