"""Stock ground-station software against the real autopilot process.

* **MAVSDK** (the native ``mavsdk`` 4.x binding, its asyncio API; no mavsdk_server process):
  connects with ``udpin://0.0.0.0:PORT`` on the autopilot's API destination, reads position
  and home, gets and sets a parameter, arms, takes off, flies an offboard position setpoint,
  lands. One ``asyncio.run`` with a total timeout; each wait is a bounded subscription.
* **MAVProxy**, headless (``--daemon --non-interactive``, HOME and MPLCONFIGDIR in tmp_path):
  fetches every parameter by MAVLink FTP (``@PARAM/param.pck``, within 3 s), lists the modes and
  shows the current one by name, changes the mode, sets a parameter (checked in the values file
  and over pymavlink).
  MAVProxy's pip dependencies pull in opencv and vtk (~1.3 GB) that a headless run never
  imports: the README's test command and CI install it with ``--no-deps`` (pyserial and future
  come with the test extra); without it the test is skipped, saying so.
"""

from __future__ import annotations

import asyncio
import importlib.util
import math
import shutil
import sys
import time
from pathlib import Path

import pytest
import yaml

from autopilot.model.sim_config import load_sim_config
from autopilot.params.store import load_schema
from gcs_scripts.flight.processes import Proc

pytestmark = pytest.mark.e2e

#: Wall-clock budget of the whole MAVSDK flight [s].
MAVSDK_TOTAL_S = 150.0
#: Wall-clock budget of one MAVSDK wait [s].
MAVSDK_WAIT_S = 40.0


# --- MAVSDK ----------------------------------------------------------------------------------------
async def first(stream, condition, what: str, timeout_s: float = MAVSDK_WAIT_S):
    """The first item of the async ``stream`` that satisfies ``condition`` (bounded)."""
    last = [None]

    async def scan():
        async for item in stream:
            last[0] = item
            if condition(item):
                return item

    try:
        return await asyncio.wait_for(scan(), timeout_s)
    except TimeoutError:
        raise AssertionError(f"MAVSDK: no {what} within {timeout_s:g} s (last: {last[0]})") from None


async def mavsdk_flight(api_port: int) -> dict:
    from mavsdk.asyncio import Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
    from mavsdk.asyncio.plugins.param import ParamAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.component_type import ComponentType

    seen: dict = {}
    async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as m:
        await m.add_any_connection(f"udpin://0.0.0.0:{api_port}")
        system = await m.first_autopilot(timeout_s=20.0)
        assert system is not None, "MAVSDK found no autopilot"
        tel, action = TelemetryAsync(system), ActionAsync(system)
        param, offboard = ParamAsync(system), OffboardAsync(system)

        seen["position"] = await first(tel.subscribe_position(), lambda p: math.isfinite(p.latitude_deg),
                                       "position")
        seen["home"] = await first(tel.subscribe_home(), lambda h: math.isfinite(h.latitude_deg), "home")
        seen["land_speed"] = await param.get_param_float("MPC_LAND_SPEED")
        await param.set_param_float("MPC_LAND_SPEED", 0.8)
        seen["land_speed_set"] = await param.get_param_float("MPC_LAND_SPEED")
        # MAVSDK 4 sends its own takeoff altitude (default 2 m) in NAV_TAKEOFF param7
        seen["takeoff_alt"] = await action.get_takeoff_altitude()

        seen["health"] = await first(tel.subscribe_health(),
                                     lambda h: h.is_armable and h.is_local_position_ok,
                                     "health: armable, local position ok")
        await action.arm()
        await action.takeoff()
        alt = seen["takeoff_alt"]
        await first(tel.subscribe_position(), lambda p: abs(p.relative_altitude_m - alt) < 0.15,
                    f"relative altitude {alt} m")

        await offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -alt, 0.0))
        await offboard.start()
        target = PositionNedYaw(1.0, 0.0, -alt, 0.0)
        await offboard.set_position_ned(target)

        def at_target(pv) -> bool:
            p = pv.position
            return math.dist((p.north_m, p.east_m, p.down_m), (1.0, 0.0, -alt)) < 0.15

        seen["offboard"] = await first(tel.subscribe_position_velocity_ned(), at_target, "offboard target")
        await offboard.stop()
        await action.land()
        await first(tel.subscribe_in_air(), lambda a: not a, "on the ground")
        await first(tel.subscribe_armed(), lambda a: not a, "auto-disarm")
    return seen


def test_mavsdk_connects_reads_telemetry_and_params_arms_takes_off_flies_offboard_and_lands(start_pair):
    pytest.importorskip("mavsdk.asyncio", reason="the mavsdk 4.x package (pip install 'navig8-sitl[test]')")
    pair = start_pair()
    seen = asyncio.run(asyncio.wait_for(mavsdk_flight(pair.api_port), MAVSDK_TOTAL_S))
    home = load_sim_config()["home"]
    assert seen["home"].latitude_deg == pytest.approx(home["lat_deg"], abs=1e-6)
    assert seen["home"].longitude_deg == pytest.approx(home["lon_deg"], abs=1e-6)
    assert seen["home"].absolute_altitude_m == pytest.approx(home["alt_m"], abs=0.05)
    assert seen["position"].latitude_deg == pytest.approx(home["lat_deg"], abs=1e-5)
    assert seen["land_speed"] == pytest.approx(0.5)
    assert seen["land_speed_set"] == pytest.approx(0.8)
    assert yaml.safe_load(pair.params_path.read_text())["MPC_LAND_SPEED"] == pytest.approx(0.8)


# --- MAVProxy --------------------------------------------------------------------------------------
MAVPROXY_MISSING = importlib.util.find_spec("MAVProxy") is None


#: What MAVProxy's "param fetch" over MAVLink FTP may take, from the first HEARTBEAT it hears [s wall].
MAVPROXY_FTP_FETCH_S = 3.0


@pytest.mark.skipif(MAVPROXY_MISSING, reason="MAVProxy not installed (pip install --no-deps MAVProxy; "
                                             "see docs/ground-stations.md: Real ground-station clients)")
def test_mavproxy_headless_fetches_every_parameter_by_ftp_names_and_changes_modes_and_sets_a_parameter(
        start_pair, tmp_path):
    pair = start_pair()
    home_dir = tmp_path / "home"
    home_dir.mkdir()
    mavproxy = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent))
    argv = [mavproxy] if mavproxy else [sys.executable, "-m", "MAVProxy.mavproxy"]
    # "param fetch" reads @PARAM/param.pck over MAVLink FTP. MAVProxy only sets a parameter it
    # has fetched, so the set repeats until the list is in; "param show" prints its cache, which
    # follows the vehicle's PARAM_VALUE echoes. "mode" lists the modes once the vehicle is known
    # (the commands run at start, before). MAVProxy 1.8.75's own "mode NAME" cannot set a PX4 mode
    # (it hands pymavlink's px4_map tuple to set_mode: "required argument is not a float", before
    # anything is sent); the project's MAVProxy module (gcs_scripts.client.mavproxy_modes)
    # (loaded by the first --cmd command, after MAVProxy's own modules) replaces the command,
    # so "mode POSCTL" sends px4_map's DO_SET_MODE(81, 3, 0) (base mode
    # flags, main, sub). "ftp list" lists the component metadata files (ListDirectory).
    cmds = ("module load gcs_scripts.client.mavproxy_modes; param fetch; repeat add 1 mode; "
            "repeat add 0.5 param set MPC_TKO_SPEED 1.75; repeat add 0.5 param show MPC_TKO_SPEED; "
            "repeat add 1 mode POSCTL; repeat add 2 ftp list component")
    proc = Proc([*argv, f"--master=udpin:127.0.0.1:{pair.api_port}", "--daemon", "--non-interactive",
                 "--source-system=250", "--state-basedir", str(tmp_path), "--nowait", f"--cmd={cmds}"],
                env={"HOME": str(home_dir), "MPLCONFIGDIR": str(tmp_path / "mpl")}, cwd=tmp_path)
    with proc:
        proc.wait_for_line(r"Detected vehicle", timeout_s=60)
        t0 = time.monotonic()
        proc.wait_for_line(rf"Received {len(load_schema())} parameters \(ftp\)", timeout_s=30)
        fetch_s = time.monotonic() - t0
        print(f"MAVProxy param fetch by FTP: {fetch_s:.2f} s")
        proc.wait_for_line(r"Mode LOITER", timeout_s=10)  # the boot mode (Hold), by name
        listed = proc.wait_for_line(r"Available modes:.*POSCTL.*", timeout_s=10).group(0)
        proc.wait_for_line(r"Loaded module gcs_scripts\.client\.mavproxy_modes", timeout_s=5)
        proc.wait_for_line(r"Mode POSCTL", timeout_s=20)
        proc.wait_for_line(r"MPC_TKO_SPEED\s+1\.75", timeout_s=30)
        proc.wait_for_line(r"^\s+parameters\.json\t\d+", timeout_s=20)  # MAVProxy's "ftp list"
    assert fetch_s < MAVPROXY_FTP_FETCH_S, f"param fetch by FTP took {fetch_s:.1f} s"
    for name in ("POSCTL", "LOITER", "TAKEOFF", "LAND", "RTL", "MISSION", "OFFBOARD"):
        assert name in listed
    assert not any("ftp" in line.lower() and "fail" in line.lower() for line in proc.stdout_lines)
    assert not any("not a float" in line for line in proc.stdout_lines)
    assert yaml.safe_load(pair.params_path.read_text())["MPC_TKO_SPEED"] == pytest.approx(1.75)
    v = pair.connect(ready=False)  # the API port is ours again
    assert v.get_param("MPC_TKO_SPEED") == pytest.approx(1.75)
    v.close()
