"""Upload a waypoint mission, fly it, report the items reached, download it back.

    python -m gcs_scripts.tools.mission square.yaml          # YAML mission (gcs_scripts.client.mission_files)
    python -m gcs_scripts.tools.mission survey.plan          # QGroundControl .plan file

The flight card: clear the vehicle's mission, upload, download and compare (the upload is
checked before anything flies), arm (retrying while the pre-arm checks fail), switch to
MISSION, follow MISSION_CURRENT / MISSION_ITEM_REACHED until the last item is reached (and, if
the mission ends in a landing, until the vehicle has landed and disarmed), and report.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from autopilot.navigation.mission_items import MissionItem
from gcs_scripts.cli import add_connection_args, guarded
from gcs_scripts.client import mission_files
from gcs_scripts.client.protocols import same_item
from gcs_scripts.client.vehicle import MissionError, Vehicle, connect, mavlink
from gcs_scripts.flight.plan import arm_when_ready

__all__ = ["MissionReport", "run", "main", "load_items", "fly_mission"]


@dataclass(frozen=True)
class MissionReport:
    """What a mission flight did: the items reached in order and whether the download matched."""

    uploaded: int
    reached: tuple[int, ...]
    downloaded_matches: bool
    landed: bool


def load_items(path: str) -> list[MissionItem]:
    """Mission items of a YAML or .plan file, through :mod:`gcs_scripts.client.mission_files`."""
    plan = mission_files.load_mission(path)
    return list(plan.mission)


def _compare(sent: list[MissionItem], got: list[MissionItem]) -> list[str]:
    if len(sent) != len(got):
        return [f"count: sent {len(sent)}, downloaded {len(got)}"]
    return [f"item {a.seq}: sent {a}, downloaded {b}" for a, b in zip(sent, got) if not same_item(a, b)]


def fly_mission(v: Vehicle, items: list[MissionItem], timeout_s: float, progress=print) -> MissionReport:
    """Fly an uploaded mission in MISSION mode; return the report (see the module docstring)."""
    last = len(items) - 1
    lands = items[-1].command in (mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    reached: list[int] = []

    def on_msg(msg) -> None:
        if msg.get_type() == "MISSION_ITEM_REACHED" and (not reached or reached[-1] != msg.seq):
            reached.append(msg.seq)
            progress(f"reached item {msg.seq}")

    v.listeners.append(on_msg)
    try:
        arm_when_ready(v, timeout_s)
        v.change_mode("MISSION", timeout_s=timeout_s)
        # each leg may take a while: the budget is per mission, in vehicle time, and a stall raises sooner
        budget = timeout_s * max(1, len(items))
        v.wait(
            lambda: (v.pump(), len(reached))[1],
            lambda _n: last in reached,
            timeout_s=budget,
            description=f"MISSION_ITEM_REACHED {last}",
        )
        landed = False
        if lands:
            v.wait_landed(timeout_s=timeout_s * 2)
            v.wait_disarmed(timeout_s=timeout_s)
            landed = True
    finally:
        v.listeners.remove(on_msg)
    return MissionReport(uploaded=len(items), reached=tuple(reached), downloaded_matches=True, landed=landed)


def run(path: str, *, connect_str: str, timeout_s: float, fly: bool = True, progress=print) -> MissionReport:
    """Upload the mission in ``path``, check it round-trips, optionally fly it; print the report."""
    items = load_items(path)
    if not items:
        raise ValueError(f"{path}: empty mission")
    v = connect(connect_str, timeout_s=timeout_s, progress=progress)
    try:
        v.clear_mission(timeout_s=timeout_s)
        v.upload_mission(items, timeout_s=timeout_s)
        progress(f"uploaded {len(items)} items")
        diffs = _compare(items, v.download_mission(timeout_s=timeout_s))
        for d in diffs:
            progress(f"mismatch: {d}")
        if diffs:
            raise MissionError(
                f"the downloaded mission differs from the uploaded one in {len(diffs)} item(s)"
            )
        report = MissionReport(len(items), (), True, False)
        if fly:
            report = fly_mission(v, items, timeout_s, progress)
            diffs = _compare(items, v.download_mission(timeout_s=timeout_s))
            report = MissionReport(report.uploaded, report.reached, not diffs, report.landed)
    finally:
        v.close()
    progress(
        f"items reached: {list(report.reached)} of {report.uploaded}; download matches: "
        f"{report.downloaded_matches}; landed: {report.landed}"
    )
    return report


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m gcs_scripts.tools.mission", description=__doc__.splitlines()[0]
    )
    add_connection_args(p, timeout_default=30.0)
    p.add_argument("file", help="mission file: YAML or QGroundControl .plan")
    p.add_argument("--upload-only", action="store_true", help="upload and verify, do not fly")
    a = p.parse_args(argv)

    def go() -> int:
        report = run(a.file, connect_str=a.connect, timeout_s=a.timeout, fly=not a.upload_only)
        ok = report.downloaded_matches and (a.upload_only or report.uploaded - 1 in report.reached)
        return 0 if ok else 1

    return guarded(go, p.prog)


if __name__ == "__main__":
    raise SystemExit(main())
