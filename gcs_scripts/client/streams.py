"""The telemetry a ground-station script asks for before it records or scores a flight.

:func:`request_streams` asks for HOME_POSITION (once) and, with ``truth``, the forwarded ground
truth (HIL_STATE_QUATERNION, SR_TRUTH on the autopilot, off by default) at
:data:`TRUTH_STREAM_HZ`. A refusal is fine (an older autopilot): it is reported through ``note``.
"""

from __future__ import annotations

from collections.abc import Callable

from gcs_scripts.client.vehicle import CommandFailed, Vehicle, mavlink

__all__ = ["TRUTH_STREAM_HZ", "request_streams"]

#: Rate requested for the forwarded ground truth (HIL_STATE_QUATERNION) [Hz].
TRUTH_STREAM_HZ = 100.0


def request_streams(v: Vehicle, truth: bool = True, note: Callable[[str], None] | None = None) -> None:
    """Ask for HOME_POSITION and (``truth``) the forwarded ground truth; ``note(text)`` gets each
    refusal (None: refusals are silent)."""
    requests = [(mavlink.MAV_CMD_REQUEST_MESSAGE, [mavlink.MAVLINK_MSG_ID_HOME_POSITION])]
    if truth:
        requests.append((mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                         [mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, 1e6 / TRUTH_STREAM_HZ]))
    for cmd, params in requests:
        try:
            v.command_long(cmd, params, timeout_s=2.0)
        except CommandFailed as err:
            if note is not None:
                note(f"note: {err}")
