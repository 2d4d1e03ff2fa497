"""The flight on Rerun: a live web viewer on loopback, or a recording file (design.md §7.5).

:class:`FlightView` turns :class:`gcs_scripts.view.scene.ViewSample` s and event texts into Rerun
entities on the ``sim_time`` timeline (simulation time, never the wall clock):

================================  ============================================================
``world/vehicle``                 the pose (Transform3D); under it, in B: ``frame`` (arms, tail
                                  boom), ``rotors`` (discs at their tilt), ``thrust`` (arrows)
``world/path/desired``            the desired path (whole, when the trajectory is known)
``world/path/flown``              the flown path; ``world/path/trail`` its last seconds
``errors/position/{x,y,z}``       actual minus desired position [m]
``errors/attitude/{phi,...}``     actual minus desired attitude [rad]
``actuators/<group>/<channel>``   every actuator channel the source carries (omega, alpha, beta..)
``events``                        mode, arming, failsafe and STATUSTEXT events (TextLog)
================================  ============================================================

The layout (:func:`blueprint`) opens on the 3-D view beside the error plots. Rerun is an
optional dependency (``pip install -e '.[view]'``), imported here only; nothing leaves the
machine: servers bind 127.0.0.1, the SDK sends no usage data unless an application opts in
(this one does not), and the viewer URL turns the web viewer's analytics off.
"""

from __future__ import annotations

import math
import socket
import time
import urllib.parse
from collections.abc import Callable
from pathlib import Path

import numpy as np

from autopilot.model.airframe import Airframe
from gcs_scripts.view.scene import VehicleGeometry, ViewSample, channel_group, tracking_error_columns

__all__ = ["FlightView", "ViewerUnavailable", "blueprint", "free_port", "viewer_url", "import_rerun",
           "serve_recording_file", "APP_ID", "TIMELINE"]

APP_ID = "navig8"
TIMELINE = "sim_time"
AXES = ("x", "y", "z")
ANGLES = ("phi", "theta", "psi")


class ViewerUnavailable(RuntimeError):
    """rerun-sdk is not installed (``pip install -e '.[view]'``)."""


def import_rerun():
    """The ``rerun`` module, or :class:`ViewerUnavailable` saying how to install it."""
    try:
        import rerun as rr
    except ImportError as exc:
        raise ViewerUnavailable("the viewer needs rerun-sdk: pip install -e '.[view]'") from exc
    return rr


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port free on ``host`` now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def viewer_url(web_port: int, relay_url: str, host: str = "127.0.0.1") -> str:
    """The web viewer's address, connected to ``relay_url``, its usage analytics off."""
    return f"http://{host}:{web_port}/?url={urllib.parse.quote(relay_url, safe='')}&analytics=off"


def blueprint():
    """The layout: the 3-D view on the left; position errors, attitude errors, rotor speeds,
    the other actuator channels and the event log stacked on the right."""
    import rerun.blueprint as rrb

    eye = rrb.EyeControls3D(position=[-1.0, -12.0, 10.0], look_target=[0.0, 2.0, 5.0], eye_up=[0.0, 0.0, 1.0])
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="vehicle (W: x north, y west, z up)", origin="world", eye_controls=eye),
            rrb.Vertical(
                rrb.TimeSeriesView(name="position error [m]", origin="errors/position"),
                rrb.TimeSeriesView(name="attitude error [rad]", origin="errors/attitude"),
                rrb.TimeSeriesView(name="rotor speeds ω [rad/s]", origin="actuators/omega"),
                rrb.TimeSeriesView(name="tilts α, pitch β, ... [rad]", origin="actuators",
                                   contents=["+ $origin/**", "- $origin/omega/**"]),
                rrb.TextLogView(name="events", origin="events"),
                row_shares=[3, 3, 2, 2, 2],
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


class FlightView:
    """A Rerun recording of one flight, served live and/or saved.

    Parameters
    ----------
    airframe : the vehicle drawn (rotor positions, radii, thrust constants).
    serve : serve the web viewer on 127.0.0.1 (:attr:`url`) while the flight is logged.
    rrd_path : also (or only) write the recording to this ``.rrd`` file.
    web_port, relay_port : TCP ports of the web viewer and of its data relay (default: free ones).
    rate_hz : samples taken per simulated second (the rest are skipped; default 20).
    trail_s : length of the trail behind the vehicle [s].
    flush_sim_s, flush_wall_s : samples are sent every this much simulated time [s] or wall time
        [s], whichever comes first (default 30 and 1: a live viewer lags at most a second).
    note : where the URL line goes (default print).
    """

    def __init__(self, airframe: Airframe | None = None, *, serve: bool = False, rrd_path: Path | None = None,
                 web_port: int | None = None, relay_port: int | None = None, rate_hz: float = 20.0,
                 trail_s: float = 3.0, flush_sim_s: float = 30.0, flush_wall_s: float = 1.0,
                 note: Callable[[str], None] = print):
        if not serve and rrd_path is None:
            raise ValueError("FlightView needs serve=True or an rrd_path")
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        rr = import_rerun()
        self.rr = rr
        self.geom = VehicleGeometry(airframe or Airframe.from_yaml())
        self.period_s = 1.0 / rate_hz
        self.trail_n = max(2, int(round(trail_s * rate_hz)))
        self.flush_sim_s, self.flush_wall_s = float(flush_sim_s), float(flush_wall_s)
        self.rec = rr.RecordingStream(APP_ID, send_properties=False)
        self.url: str | None = None
        self.rrd_path = None if rrd_path is None else Path(rrd_path)
        bp = blueprint()
        if self.rrd_path is not None:
            self.rrd_path.parent.mkdir(parents=True, exist_ok=True)
        if serve:
            relay_port = relay_port or free_port()
            web_port = web_port or free_port()
            if self.rrd_path is None:
                relay = self.rec.serve_relay(bind_ip="127.0.0.1", grpc_port=relay_port, default_blueprint=bp,
                                             server_memory_limit="2GiB")
            else:  # the relay is a sink beside the file: replacing serve_relay's sink would shut it down
                self.rec.set_sinks(rr.RelayServerSink("127.0.0.1", relay_port, server_memory_limit="2GiB"),
                                   rr.FileSink(str(self.rrd_path)), default_blueprint=bp)
                relay = f"rerun+http://127.0.0.1:{relay_port}/relay"
            rr.serve_web_viewer(bind_ip="127.0.0.1", web_port=web_port, open_browser=False, connect_to=relay)
            self.url = viewer_url(web_port, relay)
            note(f"viewer: {self.url}")
        else:
            self.rec.save(str(self.rrd_path), default_blueprint=bp)
        self._last_t = self._next_t = -math.inf
        self.last_t_s = 0.0  # time of the last sample taken [s]
        self.samples = 0     # samples taken (logged or buffered)
        self._rows: list[tuple] = []
        self._trail: list[np.ndarray] = []
        self._flown: list[np.ndarray] = []
        self._flown_every = max(1, int(round(rate_hz / 5.0)))  # the flown path at 5 Hz
        self._trail_pts = max(1, int(round(trail_s * 5.0)))
        self._series_names: dict[str, tuple[str, ...]] = {}
        self._flush_t = -math.inf
        self._flush_wall = time.monotonic()
        self._static()

    # --- static content ---------------------------------------------------------------------
    def _static(self) -> None:
        rr, rec, g = self.rr, self.rec, self.geom
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log("world/vehicle/frame", rr.LineStrips3D(g.frame_segments(), radii=0.015,
                                                       colors=[[60, 60, 70]]), static=True)
        rec.log("world/vehicle/axes", rr.Arrows3D(origins=np.zeros((3, 3)), vectors=0.25 * np.eye(3),
                                                  colors=[[220, 60, 60], [60, 180, 60], [60, 90, 220]]),
                static=True)
        for i, r in enumerate(g.radius_m):
            disc = rr.LineStrips3D([g.disc_outline(r)], radii=0.006, colors=[[230, 140, 30]])
            rec.log(f"world/vehicle/rotor{i + 1}/disc", disc, static=True)
        q_tail = g.disc_quaternions(g.axes(0.0, 0.0))[1]
        rec.log("world/vehicle/rotor2", rr.Transform3D(translation=g.hub_B[1], quaternion=_xyzw(q_tail)),
                static=True)
        rec.log("world/vehicle/thrust", rr.Arrows3D.from_fields(origins=g.hub_B, radii=0.012,
                                                                colors=[[200, 40, 160]]), static=True)
        rec.log("world/path/setpoint", rr.Points3D.from_fields(radii=0.03, colors=[[40, 120, 230]]),
                static=True)
        rec.log("world/path/trail", rr.LineStrips3D.from_fields(radii=0.008, colors=[[240, 80, 40]]),
                static=True)
        rec.log("errors/position", rr.SeriesLines(names=list(AXES), colors=_COLORS), static=True)
        rec.log("errors/attitude", rr.SeriesLines(names=list(ANGLES), colors=_COLORS), static=True)

    def desired_path(self, points_W: np.ndarray) -> None:
        """The whole desired path (N, 3) [m], when the trajectory is known beforehand."""
        self.rec.log("world/path/desired", self.rr.LineStrips3D([np.asarray(points_W, dtype=float)],
                                                                 radii=0.02, colors=[[40, 120, 230]]),
                     static=True)

    # --- per-sample content -----------------------------------------------------------------
    def due(self, t_s: float) -> bool:
        """Whether a sample at ``t_s`` would be taken (``rate_hz``; time going back is a reset)."""
        return not (self._last_t <= t_s < self._next_t - 1e-9)

    def sample(self, s: ViewSample) -> bool:
        """Take ``s`` if ``rate_hz`` allows (True when taken). Samples are sent in columns every
        ``flush_sim_s`` of simulation time or ``flush_wall_s`` of wall time, whichever comes
        first (one call per entity, not per sample: the viewer's cost). Never raises on bad
        values: a non-finite pose is skipped."""
        if not self.due(s.t_s):
            return False
        pos = np.asarray(s.pos_W, dtype=float)
        q = np.asarray(s.q_WB, dtype=float)
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(q))):
            return False
        self._last_t, self._next_t = s.t_s, s.t_s + self.period_s
        self.last_t_s = float(s.t_s)
        pd = _NAN3 if s.pos_d_W is None else s.pos_d_W
        if self.samples % self._flown_every == 0:
            self._flown.append(pos)  # the flown path and the trail's points, at 5 Hz
        trail = self._flown[-self._trail_pts:] + [pos]
        self._rows.append((float(s.t_s), pos, q, pd, s.euler_d, s.actuators, trail))
        self.samples += 1
        if (s.t_s - self._flush_t >= self.flush_sim_s
                or time.monotonic() - self._flush_wall >= self.flush_wall_s):
            self.flush()
        return True

    def flush(self) -> None:
        """Send the buffered samples, one column batch per entity."""
        rows, self._rows = self._rows, []
        self._flush_wall = time.monotonic()
        if not rows:
            return
        self._flush_t = rows[-1][0]
        rr, rec, g = self.rr, self.rec, self.geom
        n = len(rows)
        idx = [rr.TimeColumn(TIMELINE, duration=np.array([r[0] for r in rows]))]
        pos = np.array([r[1] for r in rows])
        q = np.array([r[2] for r in rows])
        rec.send_columns("world/vehicle", idx,
                         rr.Transform3D.columns(translation=pos, quaternion=q[:, [1, 2, 3, 0]]))
        pd = np.array([r[3] for r in rows], dtype=float)
        ok = np.all(np.isfinite(pd), axis=1)
        if ok.any():
            t_ok = [rr.TimeColumn(TIMELINE, duration=np.array([r[0] for r, k in zip(rows, ok) if k]))]
            rec.send_columns("world/path/setpoint", t_ok, rr.Points3D.columns(positions=pd[ok]))
        errs = tracking_error_columns(pos, q, pd, np.array([r[4] for r in rows], dtype=float))
        for path, vals in zip(("errors/position", "errors/attitude"), errs):
            rec.send_columns(path, idx, rr.Scalars.columns(scalars=vals.ravel()).partition([3] * n))
        acts = [r[5] for r in rows]
        ch = {k: np.array([a.get(k, 0.0) for a in acts], dtype=float)
              for k in ("omega1", "omega2", "omega3", "alpha1", "alpha3")}
        arrows, qs = g.thrust_columns(ch["omega1"], ch["omega2"], ch["omega3"], ch["alpha1"], ch["alpha3"])
        rec.send_columns("world/vehicle/thrust", idx,
                         rr.Arrows3D.columns(vectors=arrows.reshape(-1, 3)).partition([3] * n))
        for i in (0, 2):
            cols = rr.Transform3D.columns(translation=np.tile(g.hub_B[i], (n, 1)),
                                          quaternion=qs[:, i][:, [1, 2, 3, 0]])
            rec.send_columns(f"world/vehicle/rotor{i + 1}", idx, cols)
        rec.send_columns("world/path/trail", idx,
                         rr.LineStrips3D.columns(strips=[np.asarray(r[6]) for r in rows]).partition([1] * n))
        rec.set_time(TIMELINE, duration=rows[-1][0])
        rec.log("world/path/flown", rr.LineStrips3D([np.asarray(self._flown)], radii=0.005,
                                                    colors=[[120, 120, 120]]))
        groups: dict[str, list[str]] = {}
        for a in acts:
            for name in a:
                grp = groups.setdefault(channel_group(name), [])
                if name not in grp:
                    grp.append(name)
        for grp, names in groups.items():
            names = sorted(names)
            path = f"actuators/{grp}"
            if self._series_names.get(path) != tuple(names):
                self._series_names[path] = tuple(names)
                rec.log(path, rr.SeriesLines(names=names), static=True)
            vals = np.array([[float(a.get(nm, math.nan)) for nm in names] for a in acts])
            rec.send_columns(path, idx, rr.Scalars.columns(scalars=vals.ravel()).partition([len(names)] * n))

    def event(self, t_s: float, text: str, level: str = "INFO") -> None:
        """A text event (mode, arming, failsafe, STATUSTEXT) at simulation time ``t_s``."""
        self.rec.set_time(TIMELINE, duration=float(t_s))
        self.rec.log("events", self.rr.TextLog(str(text), level=level))

    def close(self) -> None:
        """Send what is buffered and flush the sinks (the file is complete after this)."""
        self.flush()
        self.rec.flush()
        if self.url is None:
            self.rec.disconnect()


_NAN3 = np.full(3, np.nan)
_COLORS = [[220, 60, 60], [60, 170, 60], [60, 90, 220]]


def _xyzw(q_wxyz) -> list[float]:
    return [float(q_wxyz[1]), float(q_wxyz[2]), float(q_wxyz[3]), float(q_wxyz[0])]


#: Streams of served recordings, kept alive for the process's life.
_SERVING: list = []


def serve_recording_file(path: Path, *, web_port: int | None = None, relay_port: int | None = None,
                         note: Callable[[str], None] = print) -> str:
    """Serve a saved ``.rrd`` on 127.0.0.1 for replay: its chunks go to a relay the web viewer reads;
    returns the viewer URL (the servers run until the process exits)."""
    rr = import_rerun()
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such recording: {path}")
    rec = rr.RecordingStream(APP_ID, send_properties=False)
    relay_port = relay_port or free_port()
    web_port = web_port or free_port()
    relay = rec.serve_relay(bind_ip="127.0.0.1", grpc_port=relay_port, default_blueprint=blueprint(),
                            server_memory_limit="2GiB")
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    if not reader.recordings():
        raise ValueError(f"{path}: no recording in this file")
    rec.send_chunks(reader.stream(store=reader.recordings()[0]))
    rec.flush()
    _SERVING.append(rec)  # the relay lives as long as its stream
    rr.serve_web_viewer(bind_ip="127.0.0.1", web_port=web_port, open_browser=False, connect_to=relay)
    url = viewer_url(web_port, relay)
    note(f"viewer: {url}")
    return url
