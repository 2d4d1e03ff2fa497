"""``python -m autopilot`` / ``navig8-autopilot``: the autopilot process shell (design.md §6).

Parses the command line, builds :class:`autopilot.app.Autopilot`, runs its loop until
SIGINT/SIGTERM. Ports follow PX4 SITL: the simulator connects to UDP 4560; ground-station
telemetry goes from UDP 18570 to 14550 (QGroundControl, MAVProxy) and API telemetry from
14580 to 14540 (MAVSDK, pymavlink scripts). ``--instance N`` adds N to every port and sets
the system id to N + 1, so several vehicles run side by side. Every socket binds 127.0.0.1
(this machine only) unless ``--bind HOST`` or a link's own host is given; an exposed port gets
a warning line on stderr (design.md §6.3). Bad arguments or a bad YAML file
give a one-line message and exit code 2.
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

import numpy as np

from autopilot.mavlink.framing import parse_hostport
from autopilot.mavlink.signing_setup import key_from_text, read_key_text
from autopilot.mavlink.simlink import MAX_SPEED_HINT
from autopilot.mavlink.sockets import DEFAULT_BIND_HOST, check_reachable, exposure_warning
from autopilot.model.airframe import DEFAULT_AIRFRAME_PATH, ConfigError
from autopilot.model.geo import Home
from autopilot.model.sim_config import DEFAULT_SIM_PATH, load_sim_config
from autopilot.params.store import DEFAULT_VALUES_PATH, ParamError


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # exit 2 with one line, as argparse does, but without the usage dump
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="navig8-autopilot", description="Navig8 autopilot process (MAVLink, PX4-SITL style).")
    ap.add_argument(
        "--instance", type=int, default=0, help="instance N: every port + N, sysid N+1 (default 0)"
    )
    ap.add_argument(
        "--sim-port", type=int, default=None, help="UDP port the plant steps us on (default 4560+N)"
    )
    ap.add_argument(
        "--bind",
        default=DEFAULT_BIND_HOST,
        metavar="HOST",
        help="address every socket binds unless given its own (default 127.0.0.1: this machine only; "
        "another host exposes the ports to the network, with a warning)",
    )
    ap.add_argument(
        "--sim-host", default=None, metavar="HOST", help="address to bind for the plant (default --bind)"
    )
    ap.add_argument(
        "--gcs",
        default=None,
        metavar="HOST:PORT",
        help="ground-station destination (default 127.0.0.1:14550+N); 'none' to disable",
    )
    ap.add_argument(
        "--gcs-bind",
        type=_bind,
        default=None,
        metavar="[HOST:]PORT",
        help="local port of the GCS link (default 18570+N; 0 = any free port), on HOST "
        "(default --bind)",
    )
    ap.add_argument(
        "--api",
        default=None,
        metavar="HOST:PORT",
        help="API destination, MAVSDK/pymavlink (default 127.0.0.1:14540+N); 'none' to disable",
    )
    ap.add_argument(
        "--api-bind",
        type=_bind,
        default=None,
        metavar="[HOST:]PORT",
        help="local port of the API link (default 14580+N; 0 = any free port), on HOST "
        "(default --bind)",
    )
    ap.add_argument("--sysid", type=int, default=None, help="MAVLink system id (default 1+N)")
    ap.add_argument(
        "--params",
        type=Path,
        default=DEFAULT_VALUES_PATH,
        metavar="FILE",
        help="parameter values YAML it loads and persists to (default params/autopilot.yaml)",
    )
    ap.add_argument(
        "--airframe",
        type=Path,
        default=DEFAULT_AIRFRAME_PATH,
        metavar="FILE",
        help="airframe YAML (default params/navig8.yaml)",
    )
    ap.add_argument(
        "--sim-config",
        type=Path,
        default=DEFAULT_SIM_PATH,
        metavar="FILE",
        help="sim YAML for home, earth field and IMU rate (default params/sim.yaml)",
    )
    ap.add_argument(
        "--feedback",
        choices=("ekf", "truth"),
        default="ekf",
        help="outer-loop feedback: ekf (default) or truth (test mode: HIL_STATE_QUATERNION)",
    )
    ap.add_argument(
        "--speed",
        default="1",
        metavar="max|FACTOR",
        help="expected simulation speed, scales wall-clock link timeouts (default 1)",
    )
    ap.add_argument(
        "--sim-timeout",
        type=float,
        default=None,
        metavar="S",
        help="simulator silence counted as link loss [vehicle s, scaled by --speed] (default COM_SIM_LOSS_T)",
    )
    ap.add_argument(
        "--signing-key",
        default=None,
        metavar="HEX|PASSPHRASE",
        help="enable MAVLink 2 signing: 64 hex digits, or a passphrase hashed with SHA-256",
    )
    ap.add_argument(
        "--signing-key-file",
        type=Path,
        default=None,
        metavar="FILE",
        help="as --signing-key, read from the first line of FILE (kept off the process list; "
        "a warning if others may read it)",
    )
    return ap


def _bind(text: str) -> tuple[str | None, int]:
    """``[HOST:]PORT`` -> (host or None, port 0-65535)."""
    host, _, port = text.rpartition(":")
    try:
        p = int(port)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected [HOST:]PORT, got {text!r}") from None
    if not 0 <= p <= 65535:
        raise argparse.ArgumentTypeError(f"port out of range in {text!r}")
    return host or None, p


def _read_key_file(path: Path) -> str:
    """The key text of a ``--signing-key-file`` (its first line); ValueError in one line."""
    try:
        text = read_key_text(path)
    except ValueError as exc:
        raise ValueError(f"--signing-key-file {exc}") from None
    if path.stat().st_mode & 0o077:
        print(f"navig8-autopilot: warning: --signing-key-file {path} may be read by other users "
              "(chmod 600 it)", file=sys.stderr, flush=True)
    return text


def _signing_key(text: str | None) -> bytes | None:
    return None if text is None else key_from_text(text)


def _remote(text: str | None, default_port: int) -> tuple[str, int] | None:
    if text is None:
        return ("127.0.0.1", default_port)
    if text.lower() == "none":
        return None
    return parse_hostport(text, default_host="127.0.0.1")


def config_from_args(args):
    from autopilot.app import AutopilotConfig

    n = args.instance
    if n < 0 or n > 200:
        raise ValueError("--instance must be in [0, 200]")
    sysid = args.sysid if args.sysid is not None else n + 1
    if not 1 <= sysid <= 255:
        raise ValueError("--sysid must be in [1, 255]")
    if args.speed == "max":
        speed = MAX_SPEED_HINT
    else:
        try:
            speed = float(args.speed)
        except ValueError:
            raise ValueError(f"--speed expects max or a positive number, got {args.speed!r}") from None
        if not speed > 0:
            raise ValueError("--speed must be > 0")
    sim = load_sim_config(args.sim_config)
    try:
        home_s = sim["home"]
        home = Home(float(home_s["lat_deg"]), float(home_s["lon_deg"]), float(home_s["alt_m"]))
        mag_ned = np.asarray(sim["sensors"]["mag_field_ned"], dtype=float).reshape(3)
        imu_rate = float(sim["link"]["imu_rate_hz"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(
            f"{args.sim_config}: needs home.lat_deg/lon_deg/alt_m, sensors.mag_field_ned, "
            f"link.imu_rate_hz ({exc})"
        ) from exc
    from autopilot.app import mag_field_from_ned

    def port(v, default):
        p = default + n if v is None else v
        if not 0 <= p <= 65535:
            raise ValueError(f"port {p} out of range")
        return p

    def link_bind(opt, remote_opt, default):
        """(host, port) of a ground-station link: its own host, else --bind (design.md §6.3)."""
        host, p = opt if opt is not None else (None, None)
        return (host or args.bind, 0 if opt is None and remote_opt == "none" else port(p, default))

    gcs_bind, api_bind = link_bind(args.gcs_bind, args.gcs, 18570), link_bind(args.api_bind, args.api, 14580)
    gcs_remote, api_remote = _remote(args.gcs, 14550 + n), _remote(args.api, 14540 + n)
    for what, bind, remote, opt in (("--gcs", gcs_bind, gcs_remote, "--gcs-bind"),
                                    ("--api", api_bind, api_remote, "--api-bind")):
        if remote is not None:
            check_reachable(what, bind[0], remote[0], opt)
    return AutopilotConfig(
        sim_bind=(args.sim_host or args.bind, port(args.sim_port, 4560)),
        gcs_bind=gcs_bind,
        gcs_remote=gcs_remote,
        api_bind=api_bind,
        api_remote=api_remote,
        sysid=sysid,
        params_path=args.params,
        airframe_path=args.airframe,
        home=home,
        mag_field_W=mag_field_from_ned(mag_ned),
        imu_rate_hz=imu_rate,
        feedback=args.feedback,
        speed_hint=speed,
        sim_timeout_s=args.sim_timeout,
        signing_key=_signing_key(args.signing_key if args.signing_key_file is None
                                 else _read_key_file(args.signing_key_file)),
        signing_key_file=args.signing_key_file,
    )


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    prog = "navig8-autopilot"
    try:
        cfg = config_from_args(args)
        from autopilot.app import Autopilot

        ap = Autopilot(cfg)
    except (ConfigError, ParamError, ValueError) as exc:
        # one line: YAML parser messages span several
        print(f"{prog}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"{prog}: error: cannot open a socket: {exc}", file=sys.stderr)
        return 2
    stop = {"flag": False}

    def _stop(signum, frame):
        stop["flag"] = True

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    for problem in ap.params.load_problems:
        print(f"{prog}: warning: {problem}", file=sys.stderr, flush=True)
    for what, host, port in (("simulator link", cfg.sim_bind[0], ap.sim.port),
                             ("GCS link", cfg.gcs_bind[0], ap.gcs.port),
                             ("API link", cfg.api_bind[0], ap.api.port)):
        warning = exposure_warning(prog, what, host, port)  # design.md §6.3: loopback unless asked
        if warning:
            print(warning, file=sys.stderr, flush=True)
    print(f"{prog}: sysid {cfg.sysid}, feedback {cfg.feedback}, params {cfg.params_path}", flush=True)
    print(f"{prog}: simulator link: listening on udp {cfg.sim_bind[0]}:{ap.sim.port}", flush=True)
    print(f"{prog}: GCS link: udp {cfg.gcs_bind[0]}:{ap.gcs.port} -> {cfg.gcs_remote}", flush=True)
    print(f"{prog}: API link: udp {cfg.api_bind[0]}:{ap.api.port} -> {cfg.api_remote}", flush=True)
    print(f"{prog}: ready", flush=True)
    try:
        ap.run(stop=lambda: stop["flag"])
    finally:
        ap.close()
        if ap.steps:
            print(
                f"{prog}: {ap.steps} steps, {1e6 * ap.step_wall_s / ap.steps:.0f} µs per step"
                " (autopilot side, wall)",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
