"""The software-in-the-loop server of ``sailsim serve``: one boat advanced against the wall clock, its
instruments streamed as NMEA 0183 and Signal K, steering commands taken from the wire.

The run is a :class:`sailsim.sim.Run` of the scenario whose ``[control]`` became a
:class:`sailsim.scenario.Replay` over the scenario's own controller (its fallback), with no commands
yet: its controller (:class:`sailsim.control.remote.RemoteController`) samples every ``period`` (0.1 s,
or a divisor of it that the scenario's controller needs), and the server advances the run one sample at a
time, each at its due time (:class:`sailsim.serve.pacing.Pacer`), on the engine the scenario's ``[solver]
engine`` resolves to (under ``"auto"`` the compiled one where JAX is installed, its code compiled before the
clock starts).  Between two samples it sends what the
boat measures (the observation, through ``[sensors]`` when the scenario has them) and takes the commands
that arrived: each is put into the controller's state and takes effect at the next sample.  Every
command is recorded with its arrival time (the simulated clock's reading, s) and the sample it took
effect at, so that :meth:`Server.replay_scenario` (``--out DIR``: ``DIR/scenario.toml``) replays the run
exactly with ``sailsim simulate``.

Streams: NMEA 0183 sentences (:mod:`sailsim.serve.nmea`) at 10 Hz (heading, wind, rudder, attitude) and
1 Hz (position, speeds), to UDP destinations and to every client of a TCP server (which may send commands
back on its socket); Signal K deltas (:mod:`sailsim.serve.signalk`) to WebSocket clients, which may send
PUT requests; NMEA commands on a UDP port.  Every input goes through :class:`sailsim.serve.intake.Intake`.
A client that does not read its stream (more than :data:`WRITE_LIMIT` bytes waiting) is disconnected.
"""

from __future__ import annotations

import asyncio
import csv
import dataclasses
import math
import sys
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import NamedTuple
from urllib.parse import urlsplit

from ..control.remote import FALLBACK, HEADING, message
from ..io import InputError, as_scenario, scenario_to_toml, write_text, writing
from ..scenario import Replay
from ..sim import Run
from ..sim.result import Result
from . import nmea, signalk
from .geo import DEFAULT_ORIGIN, to_lat_lon
from .intake import Intake
from .nmea import Reading, Received, Rejected
from .pacing import Pacer

__all__ = ["FAST_PERIOD", "SLOW_PERIOD", "WRITE_LIMIT", "Endpoint", "endpoint", "Record", "Server"]

#: Periods (s, simulated time) of the 10 Hz and 1 Hz outputs.
FAST_PERIOD, SLOW_PERIOD = 0.1, 1.0
#: Bytes that may wait in a client's send buffer before it is disconnected; longest line read (bytes).
WRITE_LIMIT, LINE_LIMIT = 1 << 18, 256


class Endpoint(NamedTuple):
    """A network endpoint: ``scheme`` (``udp``, ``tcp`` or ``ws``), ``host`` (``""``: all interfaces, for
    a server) and ``port``."""

    scheme: str
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.scheme}://{self.host}:{self.port}"


def endpoint(text: str, schemes: tuple[str, ...], option: str, host_required: bool = False) -> Endpoint:
    """The endpoint of ``text`` (``SCHEME://HOST:PORT``), an :class:`sailsim.io.InputError` naming the
    command-line ``option`` when it is not one of ``schemes`` with a port in 0-65535."""
    expected = " or ".join(f"{s}://{'HOST' if host_required else '[HOST]'}:PORT" for s in schemes)
    try:
        parts = urlsplit(text)
        port = parts.port
    except ValueError:
        parts, port = None, None
    if (
        parts is None
        or parts.scheme not in schemes
        or port is None
        or parts.path not in ("", "/")
        or (host_required and not parts.hostname)
    ):
        raise InputError("command line", option, text, expected)
    return Endpoint(parts.scheme, parts.hostname or "", port)


class Record(NamedTuple):
    """A command received: the sample it took effect at (``applied``, s), its ``arrival`` (s, simulated
    clock), ``wall`` (s after the start, wall clock), ``kind`` and ``values`` as in :class:`Replay`,
    ``source`` (where it came from) and its ``text``."""

    applied: float
    arrival: float
    wall: float
    kind: str
    values: tuple[float, float]
    source: str
    text: str


def _report(line: str) -> None:
    print(f"sailsim serve: {line}", file=sys.stderr, flush=True)


class _Datagrams(asyncio.DatagramProtocol):
    """A UDP socket: received datagrams go to ``receive(data, address)``; send errors are ignored (a
    destination nobody listens on yet)."""

    def __init__(self, receive=None):
        self.receive = receive

    def datagram_received(self, data, address):
        if self.receive is not None:
            self.receive(data, address)

    def error_received(self, error):
        pass


class Server:
    """``sailsim serve`` as a library: ``async with Server(scenario, ...) as server: await server.run()``.

    ``scenario``: a :class:`sailsim.scenario.Scenario` or a scenario table; ``nmea``: endpoints
    (``udp://HOST:PORT`` to send to, ``tcp://[HOST]:PORT`` to serve), ``signalk``: ``ws://[HOST]:PORT``,
    ``commands``: ``udp://[HOST]:PORT`` (as text or :class:`Endpoint`; port 0: the system picks one, see
    :attr:`addresses`); ``speed``: times real time (``inf``: unpaced); ``origin``: ``(lat, lon)`` (deg) of
    the frame's origin (default: the scenario's ``origin``, else :data:`sailsim.serve.geo.DEFAULT_ORIGIN`);
    ``stale_after`` (s): the scenario's controller takes over again after this long without a command;
    ``epoch``: the UTC time of ``t = 0`` (default: when the run starts); ``report``: where status lines go
    (default: stderr).
    """

    def __init__(
        self,
        scenario,
        *,
        nmea=(),
        signalk=None,
        commands=None,
        speed: float = 1.0,
        origin=None,
        stale_after: float = 5.0,
        epoch: datetime | None = None,
        report=_report,
    ):
        scenario = as_scenario(scenario)
        self.nmea = [e if isinstance(e, Endpoint) else endpoint(e, ("udp", "tcp"), "--nmea") for e in nmea]
        for e in self.nmea:
            if e.scheme == "udp" and not e.host:
                raise InputError("command line", "--nmea", str(e), "udp://HOST:PORT (where to send it)")
        self.signalk = (
            signalk
            if signalk is None or isinstance(signalk, Endpoint)
            else endpoint(signalk, ("ws",), "--signalk")
        )
        self.commands = (
            commands
            if commands is None or isinstance(commands, Endpoint)
            else endpoint(commands, ("udp",), "--commands")
        )
        if origin is None:
            origin = DEFAULT_ORIGIN if scenario.origin is None else scenario.origin
        self.settings = Replay(fallback=scenario.control, stale_after=float(stale_after))
        served = dataclasses.replace(scenario, control=self.settings, origin=tuple(map(float, origin)))
        self.scenario = as_scenario(served, "--origin")
        self.origin = self.scenario.origin
        self.run_state = Run(self.scenario)
        self.controller = self.run_state.loop.controller
        self.period = self.controller.period
        self.pacer = Pacer(speed)
        self.epoch, self.report = epoch, report
        limits = scenario.boat.limits
        self.intake = Intake(limits.delta_r_max, limits.delta_s_max)
        self.received: list[Record] = []
        self.addresses: dict[str, list[Endpoint]] = {"nmea": [], "signalk": [], "commands": []}
        self.stopped_early, self.message = False, "not started"
        names = self.run_state.model.state_names
        self._has_phi, self._has_theta = "phi" in names, "theta" in names
        self._stop = asyncio.Event()
        self._udp, self._servers = [], []
        self._tcp_clients, self._ws_clients, self._handlers = set(), set(), set()
        self._hold_before, self._mode, self._pending_angles = None, FALLBACK, None

    # ------------------------------------------------------------------------------------------ sockets

    async def __aenter__(self) -> Server:
        await self.open()
        return self

    async def __aexit__(self, *exc) -> None:
        await self.close()

    async def open(self) -> None:
        """Open every endpoint (:attr:`addresses`: where they are bound); an :class:`OSError` naming the
        endpoint when one cannot be (a port in use), the others closed again."""
        try:
            await self._open()
        except OSError as error:
            await self.close()
            raise OSError(error.errno, error.strerror or str(error), self._opening) from error

    async def _open(self) -> None:
        loop = asyncio.get_running_loop()
        for e in self.nmea:
            self._opening = str(e)
            if e.scheme == "udp":
                transport, _ = await loop.create_datagram_endpoint(
                    _Datagrams, remote_addr=(e.host, e.port), allow_broadcast=True
                )
                self._udp.append(transport)
                self.addresses["nmea"].append(e)
            else:
                server = await asyncio.start_server(
                    self._nmea_client, e.host or None, e.port, limit=LINE_LIMIT
                )
                self._bound(server, "nmea", "tcp")
        if self.signalk is not None:
            self._opening = str(self.signalk)
            try:
                from websockets.asyncio.server import serve
            except ImportError as error:
                raise ImportError(
                    "sailsim serve --signalk needs websockets: pip install 'sailsim[serve]'"
                ) from error
            server = await serve(
                self._signalk_client,
                self.signalk.host or None,
                self.signalk.port,
                process_request=self._discovery,
                max_size=4096,
            )
            self._bound(server, "signalk", "ws")
        if self.commands is not None:
            self._opening = str(self.commands)
            local = (self.commands.host or "0.0.0.0", self.commands.port)
            transport, _ = await loop.create_datagram_endpoint(
                lambda: _Datagrams(self._datagram), local_addr=local
            )
            self._servers.append(transport)
            self.addresses["commands"].append(Endpoint("udp", *transport.get_extra_info("sockname")[:2]))

    def _bound(self, server, name: str, scheme: str) -> None:
        self._servers.append(server)
        host, port = server.sockets[0].getsockname()[:2]
        self.addresses[name].append(Endpoint(scheme, host, port))

    async def close(self) -> None:
        """Close every endpoint and client."""
        for transport in self._udp:
            transport.close()
        for writer in list(self._tcp_clients):
            writer.close()
        if self._handlers:  # they end on their clients' end of file
            await asyncio.wait(list(self._handlers), timeout=1.0)
        for server in self._servers:
            server.close()
        for server in self._servers:
            if hasattr(server, "wait_closed"):
                await server.wait_closed()
        self._udp, self._servers = [], []

    # ------------------------------------------------------------------------------------------ the run

    def stop(self) -> None:
        """Stop the run at its next sample (Ctrl-C)."""
        self._stop.set()

    async def run(self) -> bool:
        """Advance the run to the scenario's ``t_final`` or until :meth:`stop`; returns its success."""
        run, period = self.run_state, self.period
        fast, slow = round(FAST_PERIOD / period), round(SLOW_PERIOD / period)
        if self.epoch is None:
            self.epoch = datetime.now(UTC)
        steps = math.floor(self.scenario.t_final / period + 1e-9)
        if run.compiled is not None:  # the sockets served meanwhile
            await asyncio.to_thread(self._compile)
        self.pacer.restart()
        self._emit(True)
        for k in range(1, steps + 1):
            t = k * period
            delay = self.pacer.due(t) - self.pacer.clock()
            if delay > 0.0:
                try:
                    await asyncio.wait_for(self._stop.wait(), delay)
                except TimeoutError:
                    pass
            else:
                await asyncio.sleep(0)  # inputs are read while the run catches up
            if self._stop.is_set():
                self.stopped_early = True
                break
            self._hold_before = run.hold
            if not run.advance(t):
                self.report(f"the run failed: {run.message}")
                break
            self._pending_angles = None
            self._watch_mode()
            if k % fast == 0:
                self._emit(k % slow == 0)
                late = self.pacer.record(t)
                if late:
                    self.report(late)
        self.message = (
            run.message
            if not run.success
            else f"stopped at t = {run.t:.1f} s"
            if self.stopped_early
            else f"finished at t = {run.t:.1f} s"
        )
        return run.success

    def _compile(self) -> None:
        """Compile the compiled engine's code before the clock starts (seconds; JAX's persistent cache keeps
        it for later runs): a throwaway run of the scenario takes the first two samples, whose shapes (one
        sample's segments and rows) the run's calls have, but for a cut off the sample grid (a sensor's
        sample, a reference's step) that compiles when the run reaches it."""
        warm = Run(self.scenario)
        warm.advance(self.period)
        warm.advance(2.0 * self.period)

    def _watch_mode(self) -> None:
        """Say who steers when it changes."""
        mode = int(self.run_state.hold.state.mode[0])
        if mode == self._mode:
            return
        t = self.run_state.t
        if mode == FALLBACK:
            self.report(
                f"t = {t:.1f} s: no command for {self.settings.stale_after:g} s: the scenario's "
                "controller steers again"
            )
        else:
            last = self.received[-1] if self.received else None
            what = "a heading target" if mode == HEADING else "rudder and sail angles"
            self.report(f"t = {t:.1f} s: commands steer ({what}, from {last.source if last else '?'})")
        self._mode = mode

    def reading(self) -> Reading:
        """What the instruments read now (through the ``[sensors]`` model when there is one)."""
        run = self.run_state
        o = run.observation
        value = {name: float(getattr(o, name)[0]) for name in o._fields}
        delta_r = float(run.loop.angles(run.t, run.y, run.hold)[1][0])
        latitude, longitude = to_lat_lon(value["x"], value["y"], self.origin)
        return Reading(
            run.t,
            self.epoch + timedelta(seconds=run.t),
            latitude,
            longitude,
            value["psi"],
            value["sog"],
            value["cog"],
            value["stw"],
            value["aws"],
            value["awa"],
            value["tws"],
            value["twd"],
            delta_r,
            value["phi"] if self._has_phi else None,
            value["theta"] if self._has_theta else None,
        )

    def _emit(self, position: bool) -> None:
        """Send the instruments' reading now: the 10 Hz part, and the 1 Hz part when ``position``."""
        reading = self.reading()
        lines = (nmea.position_sentences(reading) if position else []) + nmea.fast_sentences(reading)
        for transport in self._udp:
            for line in lines:
                transport.sendto(line.encode("ascii"))
        data = "".join(lines).encode("ascii")
        for writer in list(self._tcp_clients):
            if writer.transport.get_write_buffer_size() > WRITE_LIMIT:
                self.report("a TCP client does not read its stream: disconnected")
                self._tcp_clients.discard(writer)
                writer.transport.abort()
            elif not writer.is_closing():
                writer.write(data)
        if self._ws_clients:
            from websockets.asyncio.server import broadcast

            for connection in list(self._ws_clients):
                if connection.transport.get_write_buffer_size() > WRITE_LIMIT:
                    self.report("a Signal K client does not read its stream: disconnected")
                    self._ws_clients.discard(connection)
                    connection.transport.abort()
            broadcast(self._ws_clients, signalk.delta(reading, position))

    # -------------------------------------------------------------------------------------- commands in

    def _accept(self, command: Received, source: str, text: str) -> None:
        """Put a checked command into the controller's state: it takes effect at the next sample."""
        run, period = self.run_state, self.period
        applied = (round(run.t / period) + 1) * period
        arrival = min(max(self.pacer.now(), run.t), applied)
        if command.kind == "heading":
            values = (command.psi_ref, 0.0)
        else:
            held = self._pending_angles
            if held is None:
                in_force = run.loop.command(run.t, run.y, run.hold)
                held = (float(in_force.delta_s[0]), float(in_force.delta_r[0]))
            values = (
                held[0] if command.delta_s is None else command.delta_s,
                held[1] if command.delta_r is None else command.delta_r,
            )
            self._pending_angles = values
        run.replace_state(self.controller.receive(run.hold.state, message(command.kind, values, arrival)))
        wall = self.pacer.clock() - self.pacer.start
        self.received.append(Record(applied, arrival, wall, command.kind, values, source, text[:100]))

    def _datagram(self, data: bytes, address) -> None:
        source = f"udp {address[0]}:{address[1]}"
        for command, text in self.intake.lines(address, data):
            self._accept(command, source, text)

    async def _nmea_client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        peer = writer.get_extra_info("peername") or ("?", 0)
        source = f"tcp {peer[0]}:{peer[1]}"
        self._tcp_clients.add(writer)
        self._handlers.add(asyncio.current_task())
        try:
            while not reader.at_eof():
                try:
                    line = await reader.readline()
                except ValueError:  # longer than LINE_LIMIT: dropped by the reader
                    if self.intake.admit(peer):
                        self.intake.reject(Rejected("oversize", f"a line over {LINE_LIMIT} bytes"))
                    continue
                for command, text in self.intake.lines(peer, line):
                    self._accept(command, source, text)
        except (ConnectionError, OSError):
            pass
        finally:
            self._tcp_clients.discard(writer)
            self._handlers.discard(asyncio.current_task())
            writer.close()

    def _discovery(self, connection, request):
        """Answer ``GET /signalk`` (where the stream is); refuse other paths than the stream's."""
        from http import HTTPStatus

        path = request.path.split("?")[0]
        if path.rstrip("/") == "/signalk":
            host, port = connection.local_address[:2]
            response = connection.respond(HTTPStatus.OK, signalk.discovery(host, port))
            response.headers["Content-Type"] = "application/json"
            return response
        if path != signalk.STREAM_PATH:
            return connection.respond(HTTPStatus.NOT_FOUND, f"Signal K is on {signalk.STREAM_PATH}\n")
        return None

    async def _signalk_client(self, connection) -> None:
        from websockets.exceptions import ConnectionClosed

        peer = connection.remote_address or ("?", 0)
        source = f"ws {peer[0]}:{peer[1]}"
        try:
            await connection.send(signalk.hello(self.reading()))
            self._ws_clients.add(connection)
            async for text in connection:
                if not self.intake.admit(peer):
                    continue
                try:
                    request_id, command = signalk.parse_put(
                        text, self.intake.rudder_limit, self.intake.sail_limit
                    )
                except Rejected as rejected:
                    self.intake.reject(rejected)
                    request_id = getattr(rejected, "request_id", None)
                    await connection.send(signalk.put_response(request_id, rejected))
                    continue
                if command is not None:
                    self.intake.counts["accepted"] += 1
                    self._accept(command, source, str(text)[:100])
                    await connection.send(signalk.put_response(request_id))
        except ConnectionClosed as closed:
            if (
                closed.rcvd is not None
                and closed.rcvd.code == 1009
                or closed.sent is not None
                and closed.sent.code == 1009
            ):
                self.intake.reject(Rejected("oversize", "a Signal K message over 4096 bytes"))
        finally:
            self._ws_clients.discard(connection)

    # ------------------------------------------------------------------------------------------ results

    def result(self) -> Result:
        """The trajectory served so far.  A run stopped before ``t_final`` ends, as any run does, with the
        commands held over its last step (not those of the sample at its end)."""
        run = self.run_state
        if (
            self.stopped_early
            and self._hold_before is not None
            and run.rows
            and abs(run.rows[-1][0][-1] - run.t) < 1e-9
        ):  # the last block of rows ends at the stop
            times, plant, angles, outputs = run.rows.pop()
            run.rows.append((times[:-1], plant[:-1], angles[:-1], {n: v[:-1] for n, v in outputs.items()}))
            run.rows.append((times[-1:], *run.loop.row(run.t, run.y, self._hold_before)))
            self._hold_before = None
        return run.result()

    def replay_scenario(self):
        """The scenario that replays the run with ``sailsim simulate``: ``[control] mode = "replay"`` with
        every command received, up to the time reached."""
        records = self.received
        settings = dataclasses.replace(
            self.settings,
            times=tuple(r.applied for r in records),
            arrivals=tuple(r.arrival for r in records),
            kinds=tuple(r.kind for r in records),
            values=tuple(tuple(r.values) for r in records),
        )
        return dataclasses.replace(self.scenario, control=settings, t_final=self.run_state.t)

    def write(self, out) -> list[Path]:
        """Write ``out/trajectory.csv`` (the run), ``out/scenario.toml`` (its replay) and
        ``out/commands.csv`` (every command received: when, from where, what); returns the paths."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        paths = [self.result().to_csv(out / "trajectory.csv"), out / "scenario.toml", out / "commands.csv"]
        write_text(paths[1], scenario_to_toml(self.replay_scenario()))
        with writing(paths[2]), paths[2].open("w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(["applied", "arrival", "wall", "kind", "value_1", "value_2", "source", "text"])
            for r in self.received:
                writer.writerow(
                    [
                        repr(r.applied),
                        repr(r.arrival),
                        f"{r.wall:.6f}",
                        r.kind,
                        repr(r.values[0]),
                        repr(r.values[1]),
                        r.source,
                        r.text,
                    ]
                )
        return paths
