"""Hostile HIL_SENSOR on the autopilot's simulator port while hovering (design.md §6.3: the simulator
link is pinned). Real processes (fixture ``start_pair``); the attacker is another local UDP socket
that speaks as the plant (same sysid/compid) and the pair keeps flying."""

from __future__ import annotations

import math
import time

import pytest
from e2e_util import PAIR_STALL_TIMEOUT_S, UdpPeer

from autopilot.mavlink.framing import new_parser, pack
from autopilot.mavlink.hil_codec import FIELDS_ACCEL, FIELDS_BARO, FIELDS_GYRO, FIELDS_MAG, mavlink
from gcs_scripts.client.vehicle import Vehicle

pytestmark = pytest.mark.e2e

HOVER_ALT_M = 2.0
WATCH_S = 3.0          # vehicle seconds watched after the attack
ALT_TOL_M = 0.05
ALL_FIELDS = FIELDS_ACCEL | FIELDS_GYRO | FIELDS_MAG | FIELDS_BARO


def hil_sensor(t_us: int, value: float | None = None) -> mavlink.MAVLink_hil_sensor_message:
    """A HIL_SENSOR at ``t_us``: a hovering vehicle's readings, or every float field ``value``."""
    if value is None:
        f = (0.0, 0.0, -9.81, 0.0, 0.0, 0.0, 0.2, 0.0, 0.4, 1013.0, 0.0, 1113.0, 15.0)
    else:
        f = (value,) * 13
    return mavlink.MAVLink_hil_sensor_message(t_us, *f, ALL_FIELDS, 0)


def vehicle_time_us(v: Vehicle) -> int:
    att = v.wait_message("ATTITUDE", timeout_s=5)
    return int(att.time_boot_ms) * 1000


def relative_alt_m(v: Vehicle) -> float:
    m = v.messages.get("LOCAL_POSITION_NED")
    return math.nan if m is None else -float(m.z)


@pytest.mark.parametrize("attack", ["time_1", "nan_fields", "time_plus_1e9"])
def test_a_hostile_hil_sensor_from_another_port_leaves_the_hover_alone(start_pair, attack):
    """Row 5 (time_usec = 1 or NaN fields from another source port: was "Simulator restarted",
    disarmed, fell from 2 m) and row 4 (vehicle time + 1e9 µs: was the autopilot dead)."""
    pair = start_pair()
    v = pair.connect()
    v.arm()
    v.takeoff(HOVER_ALT_M)
    v.wait_altitude(HOVER_ALT_M - 0.1, HOVER_ALT_M + 0.1, hold_s=2.0, timeout_s=30)
    mode0 = v.mode
    n0 = len(v.statustexts)
    alt0 = relative_alt_m(v)
    t_us = vehicle_time_us(v)
    msg = {"time_1": hil_sensor(1), "nan_fields": hil_sensor(t_us + 10_000, math.nan),
           "time_plus_1e9": hil_sensor(t_us + 1_000_000_000)}[attack]
    with UdpPeer(sysid=1, compid=51) as attacker:  # the plant's own identity, from another port
        for _ in range(5):
            attacker.send(msg, ("127.0.0.1", pair.sim_port))
        # watch WATCH_S vehicle seconds: armed, same mode, altitude held (a stall guard, no wall bound)
        alts = _watch_hover(pair, v, n0, alt0, mode0, after="the attack")
        assert attacker.recv(0.0) is None                  # never answered, never greeted
    assert max(abs(a - alt0) for a in alts) < ALT_TOL_M, (min(alts), max(alts), alt0)
    assert not any("Simulator" in t for t in v.statustexts[n0:]), v.statustexts[n0:]
    # the ground station is told, once: the foreign sender was dropped
    assert sum("Sim link: packets from" in t for t in v.statustexts[n0:]) == 1, v.statustexts[n0:]
    assert pair.autopilot.popen.poll() is None and pair.sitl.popen.poll() is None
    v.land()
    v.wait_landed(timeout_s=60)
    v.close()


def _watch_hover(pair, v: Vehicle, n0: int, alt0: float, mode0, after: str = "the glitch") -> list[float]:
    """WATCH_S vehicle seconds: alive, armed, same mode; the altitudes seen (``after``: what the
    failure messages say it followed)."""
    t_end = v.clock.now() + WATCH_S
    stall_at = time.monotonic() + PAIR_STALL_TIMEOUT_S
    alts = []
    while v.clock.now() < t_end:
        assert time.monotonic() < stall_at, "vehicle time stopped: the plant stalled"
        v.pump()
        assert pair.autopilot.popen.poll() is None, "the autopilot died"
        assert v.armed, f"disarmed after {after}: {v.statustexts[n0:]}"
        assert v.mode == mode0, f"mode {v.mode} after {after}: {v.statustexts[n0:]}"
        alts.append(relative_alt_m(v))
    return alts


@pytest.mark.parametrize("glitch", ["ahead_0.4s", "time_0"])
def test_one_glitched_sample_from_the_plants_own_address_leaves_the_hover_intact(start_pair, glitch):
    """One HIL_SENSOR 0.4 s ahead, or at t = 0, from the plant's own address and identity (through
    the relay: a plant clock glitch, or anything between the processes). Was: every real sample
    after it refused as behind, the lockstep plant waiting, the link lost and the vehicle disarmed
    at 2 m. Now it is held until the plant re-sends it, which the plant never does (design.md §6.3)."""
    pair = start_pair(relay=True)
    v = pair.connect()
    v.arm()
    v.takeoff(HOVER_ALT_M)
    v.wait_altitude(HOVER_ALT_M - 0.1, HOVER_ALT_M + 0.1, hold_s=2.0, timeout_s=30)
    mode0, n0, alt0 = v.mode, len(v.statustexts), relative_alt_m(v)
    t_us = vehicle_time_us(v)
    msg = hil_sensor(t_us + 400_000 if glitch == "ahead_0.4s" else 0)
    pair.relay.inject(pack(new_parser(1, 51), msg))  # the plant's sysid/compid, from its address
    alts = _watch_hover(pair, v, n0, alt0, mode0)
    assert max(abs(a - alt0) for a in alts) < ALT_TOL_M, (min(alts), max(alts), alt0)
    assert not any("Simulator" in t for t in v.statustexts[n0:]), v.statustexts[n0:]
    assert pair.autopilot.popen.poll() is None and pair.sitl.popen.poll() is None
    v.land()
    v.wait_landed(timeout_s=60)
    v.close()
