"""``python -m sitl`` / ``navig8-sitl``: the Navig8 plant process (design.md §3, §6.1).

Builds the plant from the airframe and simulation YAML files and serves it over the
lockstep simulator link (:mod:`sitl.link`). Bad arguments and bad YAML give one line on
stderr and exit code 2; SIGINT/SIGTERM stop cleanly (the truth log is closed).
"""

from __future__ import annotations

import argparse
import math
import signal
import socket
import sys

import numpy as np

from autopilot.mavlink.framing import parse_hostport
from autopilot.mavlink.hil_codec import HilCodec
from autopilot.mavlink.sockets import DEFAULT_BIND_HOST, check_reachable, exposure_warning
from autopilot.model.airframe import DEFAULT_AIRFRAME_PATH, Airframe, ConfigError
from autopilot.model.geo import Home
from autopilot.model.sim_config import DEFAULT_SIM_PATH, load_sim_config
from sitl.faults import FaultSet, parse_faults
from sitl.link import RECONNECT_MODES, HilServer, LinkConfig
from sitl.perturb import PlantSetup, hover_trim_or_explain, plant_setup
from sitl.plant import Plant
from sitl.trim import TrimError
from sitl.truthlog import TruthLog
from sitl.wind import WIND_MODELS

__all__ = ["main", "build_parser"]

PROG = "navig8-sitl"
EXIT_USAGE = 2
EXIT_RUNTIME = 1


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error and exit code 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        sys.stderr.write(f"{self.prog}: error: {message} (see --help)\n")
        sys.exit(EXIT_USAGE)


def _positive(text: str, expected: str, name: str) -> float:
    """A finite number > 0; else an argparse error: ``{expected}, got ...`` / ``{name} must be > 0``."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{expected}, got {text!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"{name} must be > 0, got {text!r}")
    return v


def _speed(text: str) -> float | None:
    if text == "max":
        return None
    return _positive(text, "expected 'max' or a positive factor", "speed factor")


def _hostport(text: str) -> tuple[str, int]:
    try:
        return parse_hostport(text, default_host=None)  # the plant needs the autopilot host
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _port(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 0 <= v < 65536:
        raise argparse.ArgumentTypeError(f"port out of range: {v}")
    return v


def _initial(text: str) -> tuple[float, float, float] | None:
    """``ground`` -> None; ``hover:X,Y,Z`` -> the W position [m]."""
    if text == "ground":
        return None
    kind, _, rest = text.partition(":")
    parts = rest.split(",")
    if kind != "hover" or len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected 'ground' or 'hover:X,Y,Z', got {text!r}")
    try:
        xyz = tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"hover position must be three numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in xyz):
        raise argparse.ArgumentTypeError(f"hover position must be finite, got {text!r}")
    return xyz


def _duration(text: str) -> float:
    return _positive(text, "expected seconds", "duration")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog=PROG, description="Navig8 tilt-rotor plant: a lockstep MAVLink simulator "
                "(PX4 simulator interface: HIL_SENSOR out, HIL_ACTUATOR_CONTROLS in).")
    p.add_argument("--autopilot", type=_hostport, default=("127.0.0.1", 4560), metavar="HOST:PORT",
                   help="where the autopilot listens (default 127.0.0.1:4560)")
    p.add_argument("--port", type=_port, default=0, metavar="N",
                   help="local UDP port to send from and listen on (default: ephemeral)")
    p.add_argument("--bind", default=DEFAULT_BIND_HOST, metavar="HOST",
                   help="address to bind (default 127.0.0.1: this machine only; another host exposes "
                        "the port to the network, with a warning; needed for an --autopilot elsewhere)")
    p.add_argument("--seed", type=int, default=0, metavar="N",
                   help="random seed of wind and sensors (default 0)")
    p.add_argument("--wind", choices=WIND_MODELS, default=None,
                   help="wind model (default: wind.model of the sim file)")
    p.add_argument("--speed", type=_speed, default=None, metavar="max|FACTOR",
                   help="'max' (lockstep as fast as the pair can go, default) or a real-time factor")
    p.add_argument("--params", default=str(DEFAULT_AIRFRAME_PATH), metavar="FILE",
                   help="airframe YAML (default params/navig8.yaml)")
    p.add_argument("--sim", action="append", default=[], metavar="FILE|SECTION.KEY=VALUE",
                   help="the simulation YAML (default params/sim.yaml), or (repeatable) a setting of it "
                        "changed for this run, e.g. sensors.fix_latency=0.04 (design.md §3.7)")
    p.add_argument("--plant", action="append", default=[], metavar="NAME=VALUE|NAME=xFACTOR",
                   help="change the plant's airframe (repeatable; after the sim file's plant.changes): a "
                        "field of the airframe YAML or a group (C_T, inertia), e.g. mass=x1.2, "
                        "motor_tau=0.06; the autopilot's model is untouched (design.md §3.7)")
    p.add_argument("--fault", action="append", default=[], metavar="UNIT[:INSTANCE]=TYPE@T",
                   help="fail a part of the plant at simulated time T [s] (repeatable), e.g. "
                        "motor:2=stuck@60, mag=garbage@30 (design.md §3.9)")
    p.add_argument("--truth-log", default=None, metavar="FILE", help="write ground truth per step as CSV")
    p.add_argument("--duration", type=_duration, default=None, metavar="S",
                   help="stop after S simulated seconds (default: run until stopped)")
    p.add_argument("--initial", type=_initial, default=None, metavar="ground|hover:X,Y,Z",
                   help="start resting on the ground (default) or in the full-plant hover trim at X,Y,Z "
                        "(W frame: x north, y west, z up) [m]")
    p.add_argument("--on-reconnect", choices=RECONNECT_MODES, default="reset",
                   help="when the autopilot returns after a silence: reset the plant (default) or continue")
    p.add_argument("--noiseless", action="store_true", help="turn every sensor noise, bias and latency off")
    p.add_argument("--precise-truth", action="store_true",
                   help="also send the ground truth as ODOMETRY at float32 precision (HIL_STATE_QUATERNION "
                        "quantises position to ~1 cm and velocity to 1 cm/s), for truth-feedback test runs; "
                        "not for PX4, which would fuse it as vision")
    return p


def _home(cfg: dict) -> Home:
    h = cfg.get("home", {})
    try:
        home = Home(float(h["lat_deg"]), float(h["lon_deg"]), float(h["alt_m"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"sim config [home]: needs numeric lat_deg, lon_deg, alt_m ({exc})") from None
    if not (abs(home.lat_deg) < 90 and abs(home.lon_deg) <= 180 and math.isfinite(home.alt_m)):
        raise ConfigError("sim config [home]: latitude/longitude/altitude out of range")
    return home


def _split_sim(args) -> None:
    """``--sim`` items: SECTION.KEY=VALUE ones become ``args.sim_overrides``, the one other is the file."""
    files = [s for s in args.sim if "=" not in s]
    if len(files) > 1:
        raise ConfigError(f"--sim: one simulation file only, got {files}")
    args.sim_overrides = [s for s in args.sim if "=" in s]
    args.sim = files[0] if files else str(DEFAULT_SIM_PATH)


def _setup(args, cfg: dict) -> PlantSetup:
    """The plant's airframe and sim config: the files, ``--noiseless``, ``--plant``, ``--sim K=V``."""
    if args.noiseless:
        cfg = {k: dict(v) for k, v in cfg.items()}
        cfg.setdefault("sensors", {})["noiseless"] = True
    return plant_setup(Airframe.from_yaml(args.params), cfg, args.plant, args.sim_overrides)


def _build_plant(args, cfg: dict) -> tuple[Plant, PlantSetup]:
    """The plant of :meth:`sitl.plant.Plant.from_sim` on :func:`_setup`, and that setup."""
    setup = _setup(args, cfg)
    plant = Plant.from_sim(setup.airframe, setup.sim, args.wind, args.seed)
    specs = parse_faults(args.fault)
    if specs:
        plant.faults = FaultSet(specs, args.seed)
    return plant, setup


def _fail(text: str) -> None:
    """One line on stderr (YAML parser messages span several lines: joined)."""
    sys.stderr.write(f"{PROG}: error: {' '.join(text.split())}\n")


def _say(text: str) -> None:
    print(text, flush=True)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        _split_sim(args)
        cfg = load_sim_config(args.sim)
        plant, setup = _build_plant(args, cfg)
        link_cfg = LinkConfig.from_section(setup.sim.get("link", {}))
        home = _home(setup.sim)
        if setup.perturbed:  # the perturbed plant must still hover (design.md §3.7)
            hover_trim_or_explain(plant, setup)
        state0 = None
        if args.initial is not None:
            hover_trim_or_explain(plant, setup)
            state0 = plant.hover_trim_state(np.array(args.initial), 0.0, 0.0)
            plant.reset(state0)

        def fresh_plant():
            """The plant as at start-up (same seed: wind and noise streams restart too)."""
            try:
                p, _ = _build_plant(args, load_sim_config(args.sim))
            except (ConfigError, TrimError) as exc:   # a YAML edited while running
                why = " ".join(str(exc).split())
                _say(f"sitl: cannot rebuild the plant ({why}); resetting its state only")
                server.plant.reset(state0)
                return server.plant
            p.reset(state0)
            return p
    except (ConfigError, TrimError) as exc:
        _fail(str(exc))
        return EXIT_USAGE
    if setup.perturbed:
        _say(f"sitl: plant perturbed (the autopilot's model is not): {setup.note}")
    if state0 is not None:
        cmd = plant.hover_trim(0.0, 0.0).command
        _say(f"sitl: initial hover trim at {args.initial}: command w1={cmd.w1!r} tail={cmd.tail!r} "
             f"w3={cmd.w3!r} a1={cmd.a1!r} a3={cmd.a3!r}")
    try:   # resolve once: a name in sendto() would be looked up on every packet
        autopilot = (socket.gethostbyname(args.autopilot[0]), args.autopilot[1])
    except OSError as exc:
        _fail(f"--autopilot: cannot resolve {args.autopilot[0]!r}: {exc}")
        return EXIT_USAGE
    try:  # design.md §6.3: loopback unless a bind host is given
        check_reachable("--autopilot", args.bind, autopilot[0], "--bind")
    except ValueError as exc:
        _fail(str(exc))
        return EXIT_USAGE
    try:
        log = TruthLog(args.truth_log) if args.truth_log else None
    except OSError as exc:
        _fail(f"cannot write the truth log: {exc}")
        return EXIT_USAGE
    try:
        server = HilServer(plant, link_cfg, HilCodec(home), autopilot, bind=(args.bind, args.port),
                           speed=args.speed, on_reconnect=args.on_reconnect, state0=state0,
                           plant_factory=fresh_plant,
                           truth_log=log, precise_truth=args.precise_truth, out=_say)
    except OSError as exc:
        _fail(f"cannot bind UDP port {args.port}: {exc}")
        if log is not None:
            log.close()
        return EXIT_RUNTIME
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: server.request_stop())
    host, port = server.address
    warning = exposure_warning(PROG, "plant", host, port)
    if warning:
        print(warning, file=sys.stderr, flush=True)
    speed = "max" if args.speed is None else f"{args.speed:g}x"
    _say(f"sitl: listening on {host}:{port}, sending to {autopilot[0]}:{autopilot[1]} "
         f"(seed {args.seed}, speed {speed}, step {1e6 / link_cfg.imu_rate_hz:.0f} us)")
    try:
        stats = server.run(args.duration)
    finally:
        server.close()
        if log is not None:
            log.close()
    _say(f"sitl: stopped at t = {server.plant.time_us / 1e6:.3f} s: {stats.steps} steps, "
         f"{stats.resends} re-sends, "
         f"{stats.stale_replies} stale replies, {stats.bad_packets} bad packets, "
         f"{stats.reconnects} reconnects, {stats.foreign_packets} foreign packets")
    return 0


if __name__ == "__main__":
    sys.exit(main())
