"""``sailsim serve SCENARIO``: the boat in real time on the wire (NMEA 0183, Signal K), steered from it."""

from __future__ import annotations

import asyncio
import math
import signal

from ..io import load_scenario
from .arguments import float_list
from .output import prepare, record

#: The files ``serve --out`` writes.
OUTPUTS = ["trajectory.csv", "scenario.toml", "commands.csv"]


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "serve",
        help="run a scenario in real time as NMEA 0183 and Signal K, steered from the wire",
        description="Run SCENARIO against the wall clock and stream the boat's instruments as NMEA 0183 "
        "(10 Hz heading, wind, rudder, attitude; 1 Hz position and speeds) and Signal K deltas; "
        "take heading targets (HSC, APB, Signal K PUT) and rudder and sail angles ($PSSMC, PUT) "
        "back. Ctrl-C stops it. With neither --nmea nor --signalk, NMEA goes to "
        "udp://127.0.0.1:10110 (OpenCPN's usual UDP port). See docs/serve.md.",
    )
    parser.add_argument("scenario", help="scenario file (TOML)")
    parser.add_argument(
        "--nmea",
        action="append",
        default=[],
        metavar="URL",
        help="udp://HOST:PORT: send the NMEA stream there; tcp://[HOST]:PORT: serve it to "
        "every client that connects (which may send commands back); repeatable",
    )
    parser.add_argument(
        "--signalk",
        metavar="ws://[HOST]:PORT",
        help="serve Signal K deltas (and take PUT requests) on ws://HOST:PORT/signalk/v1/stream",
    )
    parser.add_argument("--commands", metavar="udp://[HOST]:PORT", help="take NMEA commands on this UDP port")
    parser.add_argument(
        "--speed",
        type=_speed,
        default=1.0,
        metavar="FACTOR",
        help="times real time (default 1; inf: as fast as the machine goes)",
    )
    parser.add_argument(
        "--origin",
        type=float_list,
        metavar="LAT,LON",
        help="latitude and longitude (degrees) of the frame's origin (default: the "
        "scenario's origin, else Lake Geneva, 46.45 N 6.60 E)",
    )
    parser.add_argument(
        "--stale",
        type=_speed,
        default=5.0,
        metavar="SECONDS",
        help="the scenario's own controller steers again after this long without a command "
        "(simulated time, default 5)",
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        help="also write DIR/trajectory.csv, DIR/commands.csv and DIR/scenario.toml, which "
        "replays the run with sailsim simulate",
    )
    parser.set_defaults(run=run)


def _speed(text: str) -> float:
    """A number > 0, ``inf`` allowed (an argparse ``type``)."""
    import argparse

    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"expected a number > 0 (or inf), got {text!r}")
    return value


def run(args) -> int:
    from ..serve import Server

    if args.origin is not None and len(args.origin) != 2:
        from ..io import InputError

        raise InputError("command line", "--origin", args.origin, "LAT,LON (two numbers, degrees)")
    scenario = load_scenario(args.scenario)
    if args.out:
        prepare(args.out, OUTPUTS, [args.scenario])
    nmea = args.nmea or ([] if args.signalk else ["udp://127.0.0.1:10110"])
    server = Server(
        scenario,
        nmea=nmea,
        signalk=args.signalk,
        commands=args.commands,
        speed=args.speed,
        origin=args.origin,
        stale_after=args.stale,
    )
    return asyncio.run(_serve(server, args))


async def _serve(server, args) -> int:
    loop = asyncio.get_running_loop()
    for signum in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(signum) is signal.SIG_IGN:  # ignored since the start (a background job): kept so
            continue
        try:
            loop.add_signal_handler(signum, server.stop)
        except (NotImplementedError, RuntimeError):  # not on this platform: Ctrl-C raises KeyboardInterrupt
            pass
    async with server:
        where = [f"NMEA 0183 {e}" for e in server.addresses["nmea"]]
        where += [f"Signal K ws://{e.host}:{e.port}/signalk/v1/stream" for e in server.addresses["signalk"]]
        where += [f"commands {e}" for e in server.addresses["commands"]]
        lat, lon = server.origin
        speed = "unpaced" if math.isinf(args.speed) else f"{args.speed:g}x real time"
        server.report(
            f"serving {args.scenario} ({server.scenario.t_final:g} s, {speed}) at {abs(lat):.5f} "
            f"{'NS'[lat < 0]} {abs(lon):.5f} {'EW'[lon < 0]}: {'; '.join(where)}; Ctrl-C stops"
        )
        success = await server.run()
    server.report(f"{server.message}; {server.pacer.summary()}")
    server.report(f"commands: {server.intake.summary()}")
    if args.out:
        paths = server.write(args.out)
        record(args.out, paths)
        print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0 if success else 1
