"""sailsim serve end to end, on loopback sockets the system picks: real parsers as clients (pynmea2 for
NMEA 0183, websockets for Signal K), closed loops over the wire, the replay of a recorded run with
``sailsim simulate``, and hostile input.  Every wait has a timeout and is for an event, not a fixed time;
runs are unpaced or fast (paced only while a client needs the wall-clock time)."""

from __future__ import annotations

import asyncio
import dataclasses
import json
import math
import os
import signal
import socket
import sys
import urllib.request
from datetime import UTC, datetime

import numpy as np
import pynmea2
import pytest
from websockets.asyncio.client import connect

from conftest import children_sigint
from sailsim.analysis.step_response import step_metrics, step_scenario
from sailsim.cli import main
from sailsim.control import Command
from sailsim.control.remote import ANGLES, FALLBACK, HEADING
from sailsim.io import load_scenario, scenario_to_toml
from sailsim.scenario import Sensors
from sailsim.serve import Server, nmea, signalk, to_lat_lon, to_north_west
from sailsim.sim import simulate
from sailsim.sim.sensors import measure

EPOCH = datetime(2024, 6, 1, 12, 0, 0, tzinfo=UTC)
EXAMPLES = os.path.join(os.path.dirname(__file__), "..", "examples")
LOOPBACK = "127.0.0.1"


def serve(scenario, client, timeout: float = 120.0, clients: int = 1, **options):
    """Run a :class:`Server` for ``scenario`` on loopback with ``client(server)`` (a coroutine function,
    started before the run; the run starts once ``clients`` clients are connected to its streams, the
    server having taken them; the client sees its stream end when the server closes).
    Returns ``(server, the client's result, the status lines)``."""
    reports = []

    async def run():
        async with Server(scenario, epoch=EPOCH, report=reports.append, **options) as server:
            task = asyncio.create_task(client(server))
            async with asyncio.timeout(30.0):  # the server's own sets: no time lost, whatever the load
                while len(server._tcp_clients) + len(server._ws_clients) < clients and not task.done():
                    await asyncio.sleep(0.001)
            await server.run()
        return server, await asyncio.wait_for(task, 30.0)

    server, result = asyncio.run(asyncio.wait_for(run(), timeout))
    return server, result, reports


async def read_nmea(server, react=None):
    """A TCP client of the server's NMEA stream: every sentence parsed by pynmea2 (checksums checked),
    with its simulated time: an RMC's time stamp, and for the 10 Hz sentences the last RMC's time plus
    0.1 s per HDT since (the stream's order).  ``react(t, message, send)`` may send lines back."""
    address = server.addresses["nmea"][0]
    reader, writer = await asyncio.open_connection(address.host, address.port)
    sentences, t_fix, fast = [], None, -1
    async with asyncio.timeout(100.0):  # one deadline: a wait_for per line would yield on every line
        while line := await reader.readline():
            message = pynmea2.parse(line.decode("ascii").strip(), check=True)
            kind = message.sentence_type
            if kind == "RMC":
                stamp = datetime.combine(message.datestamp, message.timestamp)
                t_fix, fast = round((stamp - EPOCH).total_seconds(), 2), -1
            elif kind == "HDT":
                fast += 1
            if t_fix is None:
                continue  # before the first fix: no time yet
            t = t_fix if kind in ("RMC", "GGA", "VTG", "VHW") else round(t_fix + 0.1 * fast, 2)
            sentences.append((t, message))
            if react is not None:
                for text in react(t, message):
                    writer.write(text.encode("ascii"))
    writer.close()
    return sentences


def wrapped(a_deg, b_deg):
    """``a - b`` wrapped to [-180, 180) (deg)."""
    return (np.asarray(a_deg) - np.asarray(b_deg) + 180.0) % 360.0 - 180.0


def observations(server, result):
    """What the boat observed at each row of ``result`` (exactly: no sensors), as a dict of arrays."""
    names = server.run_state.model.state_names
    states = np.stack([result[name] for name in names], axis=1)
    rows = [server.run_state.loop.observe(t, states[i : i + 1]) for i, t in enumerate(result.t)]
    return {field: np.array([float(getattr(o, field)[0]) for o in rows]) for field in rows[0]._fields}


def test_every_sentence_parses_and_agrees_with_the_trajectory():
    """pynmea2 parses every sentence of the TCP stream of a 4-DOF run (valid checksums, fields in range),
    at the rates of the docs, and each value is the trajectory's at the sentence's time, to the last
    digit sent (0.1 deg, 0.01 kn, 1e-5 minute of arc)."""
    case = step_scenario(model="4dof", times=(0.0,), headings=(math.pi / 2,), t_final=12.0, initial_speed=1.0)
    server, sentences, _ = serve(case, read_nmea, nmea=[f"tcp://{LOOPBACK}:0"], speed=math.inf)
    result = server.result()
    seen = {}
    for _, message in sentences:
        seen[message.sentence_type] = seen.get(message.sentence_type, 0) + 1
    assert seen == {
        "RMC": 13,
        "GGA": 13,
        "VTG": 13,
        "VHW": 13,
        "HDT": 121,
        "MWV": 242,
        "MWD": 121,
        "RSA": 121,
        "XDR": 121,
    }
    o = observations(server, result)
    row = {round(t, 2): i for i, t in enumerate(result.t)}
    deg = {name: np.degrees(o[name]) for name in ("psi", "cog", "awa", "twd")}
    compass = {name: (-value) % 360.0 for name, value in deg.items()}
    for t, m in sentences:
        i, kind = row[t], m.sentence_type
        if kind in ("RMC", "GGA"):
            assert (
                m.lat_dir == "N"
                and m.lon_dir == "E"
                and -90 <= m.latitude <= 90
                and -180 <= m.longitude <= 180
            )
            x, y = to_north_west(m.latitude, m.longitude, server.origin)
            assert abs(x - o["x"][i]) < 0.02 and abs(y - o["y"][i]) < 0.02, (t, kind)
        if kind == "RMC":
            assert m.status == "A" and m.mode_indicator == "S"
            assert abs(m.spd_over_grnd - o["sog"][i] / nmea.KNOTS) <= 0.0051
            assert 0 <= m.true_course < 360 and abs(wrapped(m.true_course, compass["cog"][i])) <= 0.051
        elif kind == "GGA":
            assert m.gps_qual == 8 and m.num_sats == "12"
        elif kind == "VTG":
            assert abs(float(m.spd_over_grnd_kts) - o["sog"][i] / nmea.KNOTS) <= 0.0051
            assert abs(m.spd_over_grnd_kmph - o["sog"][i] * 3.6) <= 0.0051
        elif kind == "VHW":
            assert abs(float(m.water_speed_knots) - o["stw"][i] / nmea.KNOTS) <= 0.0051
            assert abs(wrapped(float(m.heading_true), compass["psi"][i])) <= 0.051
        elif kind == "HDT":
            assert m.hdg_true == "T" and 0 <= m.heading < 360
            assert abs(wrapped(float(m.heading), compass["psi"][i])) <= 0.051
        elif kind == "MWV":
            assert m.status == "A" and m.wind_speed_units == "N" and 0 <= m.wind_angle < 360
            angle, speed = (
                (compass["awa"][i], o["aws"][i])
                if m.reference == "R"
                else ((deg["psi"][i] - deg["twd"][i]) % 360.0, o["tws"][i])
            )
            assert (
                abs(wrapped(float(m.wind_angle), angle)) <= 0.051
                and abs(float(m.wind_speed) - speed / nmea.KNOTS) <= 0.0051
            )
        elif kind == "MWD":
            assert abs(wrapped(float(m.direction_true), compass["twd"][i])) <= 0.051
            assert abs(float(m.wind_speed_meters) - o["tws"][i]) <= 0.0051
        elif kind == "RSA":
            assert (
                m.rsa_starboard_status == "A"
                and abs(float(m.rsa_starboard) - math.degrees(result["delta_r"][i])) <= 0.051
            )
        elif kind == "XDR":
            (roll,) = [m.get_transducer(k) for k in range(m.num_transducers)]
            assert (roll.type, roll.units, roll.id) == ("A", "D", "ROLL")
            assert abs(float(roll.value) - math.degrees(result["phi"][i])) <= 0.051
    assert np.ptp(result["phi"]) > 0.05 and np.ptp(result["psi"]) > 0.01  # the values do vary


def test_a_signalk_stream_decodes_to_the_measured_values():
    """A Signal K client (websockets) finds the stream by ``GET /signalk``, gets the hello and one delta per
    0.1 s: with ``[sensors]`` noise the values are the sensors' measurements of the trajectory at the
    delta's time stamp (:func:`sailsim.sim.sensors.measure`, reproducible from the seed), not the truth
    (the rudder angle is not measured)."""
    sensors = Sensors(
        seed=7, heading_std=0.05, wind_angle_std=0.1, wind_speed_std=0.3, speed_std=0.05, position_std=2.0
    )
    case = dataclasses.replace(
        step_scenario(times=(0.0,), headings=(math.pi / 2,), t_final=6.0, initial_speed=1.0), sensors=sensors
    )

    async def client(server):
        address = server.addresses["signalk"][0]
        found = await asyncio.to_thread(
            lambda: json.loads(
                urllib.request.urlopen(f"http://{LOOPBACK}:{address.port}/signalk", timeout=10).read()
            )
        )
        deltas = []
        async with connect(found["endpoints"]["v1"]["signalk-ws"], open_timeout=10) as ws:
            hello = json.loads(await asyncio.wait_for(ws.recv(), 10))
            assert hello["self"] == signalk.SELF and hello["name"] == "sailsim"
            async with asyncio.timeout(60.0):
                async for text in ws:  # to the end of the run, when the server closes the stream
                    deltas.append(json.loads(text))
        return deltas

    server, deltas, _ = serve(case, client, signalk=f"ws://{LOOPBACK}:0", speed=math.inf)
    result = server.result()
    names = server.run_state.model.state_names
    states = np.stack([result[name] for name in names], axis=1)
    assert len(deltas) == 61
    for delta in deltas[:-1]:  # at t_final the sensors are not read again: the last measurement is held
        (update,) = delta["updates"]
        t = (datetime.fromisoformat(update["timestamp"].replace("Z", "+00:00")) - EPOCH).total_seconds()
        i = int(np.argmin(np.abs(result.t - t)))
        assert abs(result.t[i] - t) < 1e-9
        truth = server.run_state.loop.observe(result.t[i], states[i : i + 1])
        measured = measure(sensors, truth, round(result.t[i] * sensors.rate))
        values = {v["path"]: v["value"] for v in update["values"]}
        assert values["navigation.headingTrue"] == pytest.approx(
            (-measured.psi[0]) % (2 * math.pi), abs=1e-12
        )
        assert values["navigation.headingTrue"] != pytest.approx((-truth.psi[0]) % (2 * math.pi), abs=1e-6)
        assert values["environment.wind.angleApparent"] == pytest.approx(-measured.awa[0], abs=1e-12)
        assert values["environment.wind.speedApparent"] == pytest.approx(measured.aws[0], abs=1e-12)
        assert values["steering.rudderAngle"] == pytest.approx(result["delta_r"][i], abs=1e-12)
        assert values["navigation.attitude"] == {
            "yaw": values["navigation.headingTrue"]
        }  # 3-DOF: no roll, pitch
        if "navigation.position" in values:
            assert round(t, 6) % 1.0 == 0.0
            lat, lon = to_lat_lon(measured.x[0], measured.y[0], server.origin)
            assert values["navigation.position"] == {
                "latitude": pytest.approx(lat, abs=1e-12),
                "longitude": pytest.approx(lon, abs=1e-12),
            }
            assert values["navigation.speedThroughWater"] == pytest.approx(measured.stw[0], abs=1e-12)


def test_hsc_headings_turn_the_boat_as_the_step_response():
    """An autopilot-like client sends HSC 315 T (pi/4) once a second from t = 50 s to a boat holding pi/2
    (Fig. 4's case): the heading settles onto it as the step response with the step at the sample the
    first HSC took effect at, overshoot and settling time those of ``sailsim step-response``'s Fig. 4
    (step at 50 s); the client sees its HDT settle within the 2 % band of 315.0."""
    case = step_scenario(times=(0.0,), headings=(math.pi / 2,), t_final=75.0)
    hsc = pynmea2.HSC("AP", "HSC", ("315.0", "T", "", "M")).render() + "\r\n"

    async def client(server):
        return await read_nmea(server, lambda t, m: [hsc] if m.sentence_type == "RMC" and t >= 50.0 else [])

    server, sentences, reports = serve(case, client, nmea=[f"tcp://{LOOPBACK}:0"], speed=math.inf)
    first = server.received[0]
    assert first.kind == "heading" and first.values == (pytest.approx(math.pi / 4), 0.0)
    assert 50.0 < first.applied < 52.0 and all(r.source.startswith("tcp") for r in server.received)
    assert any("commands steer (a heading target" in line for line in reports)
    step = step_scenario(times=(0.0, first.applied), t_final=75.0)
    served = step_metrics(dataclasses.replace(server.result(), scenario=step))[0]
    alone, fig4 = step_metrics(simulate(step))[0], step_metrics(simulate(step_scenario()))[0]
    assert served.overshoot == pytest.approx(alone.overshoot, rel=0.02)
    assert served.settling_time == pytest.approx(alone.settling_time, abs=0.25)
    assert served.overshoot == pytest.approx(fig4.overshoot, rel=0.05)
    assert served.settling_time == pytest.approx(fig4.settling_time, abs=0.5)
    last = [float(m.heading) for t, m in sentences if m.sentence_type == "HDT"][-10:]
    assert np.all(np.abs(wrapped(last, 315.0)) <= served.band * 180.0 / math.pi)  # within the settling band


@pytest.mark.parametrize("name", ["step_response", "beam_reach", "gusty_course"])
def test_the_served_loop_runs_compiled_with_the_numpy_engine_numbers(name, monkeypatch):
    """Served under ``engine = "auto"`` with JAX installed, the run is on the compiled engine, the commands
    taken between its calls included: a heading target (HSC, t >= 3 s), then rudder and sail angles
    (PSSMC, t >= 6 s), each stale 2 s later.  The NumPy engine given the same commands (the replay) gives
    the same trajectory to 1e-9; the cases: the remote target over Fig. 4's reference (continuous heading
    controller), over the sampled mission guidance (4-DOF, gusts, tide), and the tracker of an open loop."""
    pytest.importorskip("jax")
    monkeypatch.setenv("SAILSIM_ENGINE", "auto")  # the suite's "auto" is NumPy (conftest.py)
    case = load_scenario(os.path.join(EXAMPLES, f"{name}.toml"))
    case = dataclasses.replace(case, t_final=10.0, output_dt=0.1)
    script = {
        3.0: nmea.sentence("APHSC", "300.0", "T", "", "M"),
        6.0: nmea.sentence("PSSMC", "-5.0", "-30.0"),
    }

    async def client(server):
        def react(t, message):
            due = [at for at in script if message.sentence_type == "RMC" and t >= at]
            return [script.pop(at) for at in due]

        return await read_nmea(server, react)

    server, _, _ = serve(case, client, nmea=[f"tcp://{LOOPBACK}:0"], speed=math.inf, stale_after=2.0)
    served = server.result()
    assert server.run_state.scenario.solver.engine == served.scenario.solver.engine == "jax"
    assert [r.kind for r in server.received] == ["heading", "angles"]
    assert set(served["remote"]) == {FALLBACK, HEADING, ANGLES}
    replay = server.replay_scenario()
    numpy = simulate(dataclasses.replace(replay, solver=dataclasses.replace(replay.solver, engine="numpy")))
    assert numpy.scenario.solver.engine == "numpy" and numpy.names == served.names
    assert len(numpy) == len(served) == 101
    for column in numpy.names:
        scale = max(1.0, np.abs(numpy[column]).max())
        np.testing.assert_allclose(served[column], numpy[column], rtol=0, atol=1e-9 * scale, err_msg=column)


class RudderFrom:
    """Open loop: the sail at ``delta_s``, the rudder at ``before``, then at ``after`` from ``t_on`` (s)."""

    period = 0.1

    def __init__(self, t_on, delta_s, before, after):
        self.t_on, self.delta_s, self.before, self.after = t_on, delta_s, before, after

    def init(self, observation):
        return None

    def step(self, state, t, observation):
        return state, Command(self.delta_s, self.after if t >= self.t_on - 1e-9 else self.before)


def test_rudder_commands_give_the_turn_rate_expected():
    """A client sends ``$PSSMC,10.0,`` (rudder 10 deg to starboard, sail kept) on the UDP command port once a
    second from t = 5 s and reads HDT on the TCP stream.  At the sample the first took effect at, the yaw
    acceleration jumps by the change of the rudder's moment over J33, the moment being
    ``-lambda_r c1_r r_r |v|^2 sin(2 delta_r)`` (the approximation of section 4.1's rudder allocation); the
    boat turns to starboard (the compass heading grows), over the next seconds at the rate of the same boat
    given the same rudder directly."""
    case = load_scenario(os.path.join(EXAMPLES, "beam_reach.toml"))
    case = dataclasses.replace(case, t_final=12.0, output_dt=0.01)
    rudder, angle = nmea.sentence("PSSMC", "10.0", ""), math.radians(10.0)

    async def client(server):
        port = server.addresses["commands"][0].port
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

        def react(t, message):
            if message.sentence_type == "RMC" and t >= 5.0:
                sender.sendto(rudder.encode(), (LOOPBACK, port))
            return []

        try:
            return await read_nmea(server, react)
        finally:
            sender.close()

    server, sentences, _ = serve(
        case, client, nmea=[f"tcp://{LOOPBACK}:0"], commands=f"udp://{LOOPBACK}:0", speed=math.inf
    )
    first = server.received[0]
    assert first.kind == "angles" and first.values == (pytest.approx(-0.8), pytest.approx(angle))
    result = server.result()
    i = int(np.argmin(np.abs(result.t - first.applied)))
    r, dt = result["r"], result.t[1] - result.t[0]
    jump = (r[i + 1] - 2.0 * r[i] + r[i - 1]) / dt**2 * dt  # r_dot after the sample minus r_dot before
    boat, speed2, before = case.boat, result["u"][i] ** 2 + result["v"][i] ** 2, case.control.delta_r
    lever = 0.5 * case.environment.rho_water * boat.rudder.area * boat.rudder.c1 * boat.rudder.r * speed2
    change = -lever * (math.sin(2.0 * angle) - math.sin(2.0 * before))
    assert jump == pytest.approx(change / boat.hull.J33, rel=0.05)
    alone = simulate(case, controller=RudderFrom(first.applied, -0.8, before, angle))
    window = (alone.t >= first.applied + 1.0) & (alone.t <= first.applied + 5.0)
    expected = np.degrees(-np.mean(alone["r"][window]))  # compass rate, deg/s
    heading = [
        (t, float(m.heading))
        for t, m in sentences
        if m.sentence_type == "HDT" and first.applied + 1.0 <= t <= first.applied + 5.0
    ]
    times, compass = np.array(heading).T
    rate = np.polyfit(times, np.degrees(np.unwrap(np.radians(compass))), 1)[0]
    assert expected > 5.0 and rate == pytest.approx(expected, rel=0.02)
    assert np.all(result["remote"][result.t > first.applied + 1e-9] == ANGLES)


def test_a_served_run_stopped_by_ctrl_c_replays_with_sailsim_simulate(tmp_path):
    """``sailsim serve ... --out DIR`` in its own process: a heading target, then (once the server says it
    steers) rudder and sail angles (over UDP), then silence (the scenario's controller steers again after
    --stale 2 s, and says so), then SIGINT.  It stops cleanly (exit 0) and ``sailsim simulate
    DIR/scenario.toml`` gives the same trajectory, row for row.  Each step waits on the server's status
    line of the one before, not on the clock: none is missed or merged, whatever the load."""
    scenario_file = tmp_path / "case.toml"
    scenario_file.write_text(
        scenario_to_toml(step_scenario(times=(0.0,), headings=(math.pi / 2,), t_final=1200.0))
    )
    out = tmp_path / "served"

    async def session():
        with children_sigint(signal.default_int_handler):  # stopped by SIGINT, even from a background job
            process = await asyncio.create_subprocess_exec(
                sys.executable,
                "-m",
                "sailsim",
                "serve",
                str(scenario_file),
                "--nmea",
                f"tcp://{LOOPBACK}:0",
                "--commands",
                f"udp://{LOOPBACK}:0",
                "--speed",
                "40",
                "--stale",
                "2",
                "--out",
                str(out),
                stderr=asyncio.subprocess.PIPE,
                stdout=asyncio.subprocess.PIPE,
            )
        banner = (await asyncio.wait_for(process.stderr.readline(), 60)).decode()
        assert "serving" in banner, banner
        tcp = int(banner.split("tcp://127.0.0.1:")[1].split(";")[0])
        udp = int(banner.split("commands udp://127.0.0.1:")[1].split(";")[0])
        log = [banner]

        async def status_lines():
            while line := await process.stderr.readline():
                log.append(line.decode())

        def said(*texts):  # these status lines, in this order
            lines = iter(log)
            return all(any(text in line for line in lines) for text in texts)

        logging = asyncio.create_task(status_lines())
        reader, writer = await asyncio.open_connection(LOOPBACK, tcp)
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        script = [  # (from this second of the stream, once the server has said this, send this)
            (3, "serving", nmea.sentence("APHSC", "300.0", "T", "", "M")),
            (6, "commands steer (a heading target", nmea.sentence("PSSMC", "-5.0", "-30.0")),
        ]
        start = None
        while line := await asyncio.wait_for(reader.readline(), 60):
            message = pynmea2.parse(line.decode().strip(), check=True)
            if message.sentence_type == "RMC":
                stamp = datetime.combine(message.datestamp, message.timestamp)
                start = start or stamp
                second = round((stamp - start).total_seconds())
                if script and second >= script[0][0] and said(script[0][1]):
                    sender.sendto(script.pop(0)[2].encode(), (LOOPBACK, udp))
                if not script and said("(rudder and sail angles", "the scenario's controller steers again"):
                    process.send_signal(signal.SIGINT)
                    break
        sender.close()
        writer.close()
        ending = asyncio.gather(process.stdout.read(), logging, process.wait())
        stdout, _, _ = await asyncio.wait_for(ending, 60)
        return process.returncode, "".join(log), stdout.decode()

    code, log, stdout = asyncio.run(asyncio.wait_for(session(), 180))
    assert code == 0, log
    assert "commands steer (a heading target" in log and "commands steer (rudder and sail angles" in log
    assert "no command for 2 s: the scenario's controller steers again" in log and "stopped at t = " in log
    assert "2 accepted, 0 ignored" in log and "scenario.toml" in stdout
    replayed = tmp_path / "replayed"
    assert main(["simulate", str(out / "scenario.toml"), "--out", str(replayed)]) == 0
    served, again = (
        np.genfromtxt(path / "trajectory.csv", delimiter=",", names=True) for path in (out, replayed)
    )
    assert served.dtype.names == again.dtype.names and len(served) == len(again) > 80
    for name in served.dtype.names:
        np.testing.assert_array_equal(served[name][:-1], again[name][:-1], err_msg=name)
        np.testing.assert_allclose(served[name][-1], again[name][-1], rtol=1e-12, atol=1e-12, err_msg=name)
    assert set(served["remote"]) == {0.0, HEADING, ANGLES}


def test_hostile_input_is_counted_and_ignored():
    """Garbage, bad checksums, out-of-range angles, unknown sentences, oversize lines and a flood of
    datagrams on the UDP port, the same on a TCP stream, bad Signal K messages: each is counted under its
    reason and ignored, the run goes on to its end, and a good command sent after all of it steers.  The
    run is at real time while the attack lasts (it all reaches a running server, whatever the load), then
    unpaced to its end."""
    case = dataclasses.replace(
        load_scenario(os.path.join(EXAMPLES, "beam_reach.toml")), t_final=10.0, output_dt=0.1
    )
    good = nmea.sentence("PSSMC", "5.0", "")

    async def attacker(server):
        udp = (LOOPBACK, server.addresses["commands"][0].port)
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        junk = [
            b"\x00\xff\xfe\x80" * 50,
            b"$APHSC,315.0,T,,M*00\r\n",
            b"$APHSC,315.0,T,,M\r\n",
            nmea.sentence("APHSC", "361.0", "T", "", "M").encode(),
            nmea.sentence("PSSMC", "80", "").encode(),
            nmea.sentence("GPRMC", "1", "A").encode(),
            b"$" + b"9" * 200 + b"\r\n",
            b"",
            b"\r\n\r\n",
        ]
        for datagram in junk:
            sender.sendto(datagram, udp)
        flood = nmea.sentence("APHSC", "10.0", "T", "", "M").encode()
        for _ in range(30):  # 3000 sentences, 100 a datagram
            sender.sendto(flood * 100, udp)
        for k in range(2000):  # and one a datagram (the system may drop some when its buffer is full)
            sender.sendto(flood, udp)
            if k % 100 == 0:
                await asyncio.sleep(0.001)
        address = server.addresses["nmea"][0]
        reader, writer = await asyncio.open_connection(address.host, address.port)
        writer.write(
            b"\xde\xad\xbe\xef\r\n"
            + b"x" * 5000
            + b"\r\n"
            + nmea.sentence("APHSC", "abc", "T", "", "M").encode()
        )
        await writer.drain()
        ws_address = server.addresses["signalk"][0]
        async with connect(f"ws://{LOOPBACK}:{ws_address.port}{signalk.STREAM_PATH}", open_timeout=10) as ws:
            await ws.recv()  # hello
            for text in [
                "not json",
                "[1]",
                json.dumps({"requestId": "a", "put": {"path": "x.y", "value": 1}}),
                json.dumps({"requestId": "b", "put": {"path": signalk.RUDDER_PATH, "value": 3.0}}),
            ]:
                await ws.send(text)
            answers = []
            async with asyncio.timeout(30.0):
                async for text in ws:  # deltas, and the answers to the four
                    answers += [json.loads(text)["statusCode"]] if "statusCode" in text else []
                    if len(answers) == 4:
                        break
            assert answers == [400] * 4
        try:
            async with connect(
                f"ws://{LOOPBACK}:{ws_address.port}{signalk.STREAM_PATH}", open_timeout=10
            ) as ws:
                await ws.send("x" * 10000)  # over the 4096-byte limit: the server closes the connection
                await asyncio.wait_for(ws.recv(), 10)
                await asyncio.wait_for(ws.recv(), 10)
        except Exception:
            pass
        # then a fresh source steers: its command sent again until taken (while the flood fills the
        # port's buffer, the system drops what comes)
        fresh = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        async with asyncio.timeout(30.0):
            while not server.received or server.received[-1].kind != "angles":
                fresh.sendto(good.encode(), udp)
                await asyncio.sleep(0.02)
        assert server.run_state.t < case.t_final - 1.0  # all of it while the run was running
        server.pacer.speed = math.inf  # the rest of the run unpaced
        fresh.close()
        sender.close()
        while await asyncio.wait_for(reader.readline(), 30):
            pass  # read the stream to its end
        writer.close()

    server, _, _ = serve(
        case,
        attacker,
        nmea=[f"tcp://{LOOPBACK}:0"],
        commands=f"udp://{LOOPBACK}:0",
        signalk=f"ws://{LOOPBACK}:0",
        speed=1.0,
        clients=0,
    )
    counts = server.intake.counts
    assert server.run_state.success and server.run_state.t == pytest.approx(10.0)
    for reason, at_least in [
        ("garbage", 4),
        ("bad_checksum", 1),
        ("no_checksum", 1),
        ("out_of_range", 3),
        ("unsupported", 2),
        ("oversize", 3),
        ("malformed", 1),
        ("flood", 3000 - 40),
    ]:
        assert counts[reason] >= at_least, (reason, dict(counts), server.intake.last_rejection)
    assert counts["accepted"] == len(server.received) >= 2  # some of the flood (a burst), and the good one
    last = server.received[-1]
    assert last.kind == "angles" and last.values[1] == pytest.approx(math.radians(5.0))
    result = server.result()
    after = (result.t > last.applied + 1e-9) & (result.t < last.arrival + server.settings.stale_after - 0.1)
    assert after.any() and np.all(result["remote"][after] == ANGLES)
    np.testing.assert_allclose(result["delta_r"][after], math.radians(5.0))


def test_bad_endpoints_and_a_port_in_use_are_one_line_errors(capsys):
    beam_reach = os.path.join(EXAMPLES, "beam_reach.toml")
    with socket.socket() as taken:
        taken.bind((LOOPBACK, 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["serve", beam_reach, "--nmea", f"tcp://{LOOPBACK}:{port}"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"tcp://127.0.0.1:{port}" in err and "address already in use" in err
    for options, message in [
        (
            ["--nmea", "ftp://x:1"],
            "field '--nmea' = 'ftp://x:1': expected udp://[HOST]:PORT or tcp://[HOST]:PORT",
        ),
        (["--nmea", "udp://:10110"], "field '--nmea' = 'udp://:10110': expected udp://HOST:PORT"),
        (["--signalk", "ws://:99999"], "field '--signalk' = 'ws://:99999'"),
        (["--origin", "95,6"], "--origin: field 'origin' = [95.0, 6.0]: expected [latitude, longitude]"),
    ]:
        assert main(["serve", beam_reach, *options]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err


def test_a_server_started_with_sigint_ignored_serves_on_until_a_sigterm(tmp_path):
    """A shell's background job starts with SIGINT ignored: the server leaves it so, as sailsim's other
    commands do (still serving a second after one), and stops cleanly on a SIGTERM."""
    scenario_file = tmp_path / "case.toml"
    scenario_file.write_text(
        scenario_to_toml(step_scenario(times=(0.0,), headings=(math.pi / 2,), t_final=1200.0))
    )

    async def session():
        with children_sigint(signal.SIG_IGN):
            process = await asyncio.create_subprocess_exec(
                sys.executable, "-m", "sailsim", "serve", str(scenario_file), "--nmea", f"tcp://{LOOPBACK}:0",
                "--commands", f"udp://{LOOPBACK}:0", "--speed", "40",
                stderr=asyncio.subprocess.PIPE, stdout=asyncio.subprocess.PIPE)
        banner = (await asyncio.wait_for(process.stderr.readline(), 60)).decode()
        assert "serving" in banner, banner
        process.send_signal(signal.SIGINT)
        with pytest.raises(TimeoutError):  # the server stops within milliseconds of a signal it takes
            await asyncio.wait_for(asyncio.shield(process.wait()), 1.0)
        process.terminate()
        _, err = await asyncio.wait_for(process.communicate(), 60)
        return process.returncode, banner + err.decode()

    code, log = asyncio.run(asyncio.wait_for(session(), 120))
    assert code == 0 and "stopped at t = " in log, log
