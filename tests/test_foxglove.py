"""The Foxglove server node (nodes/foxglove_server.py) over the Foxglove WebSocket protocol.

* Without a browser (a tornado WebSocket client in the test, rclpy probes in child processes):
  the channels and the scene of a known flock (every arrow, the leader, the forwarded
  flock/poses byte for byte, stamped with sim time); ROS subscriptions only while a client
  watches; clients that misbehave (the old subprotocol, connect-and-vanish, garbage, unknown
  channels and opcodes, wrong topics, encodings and schemas, wrong field types, NaN, a 2 MB
  message, a flood) are refused, reported at a bounded rate, and the server goes on forwarding
  the valid leader inputs (Float64, Empty, Twist) — and nothing else — to their ROS topics.
* With a real client: headless Chromium (Debian's ``chromium``) loads tests/foxglove_client.html
  from a local HTTP server while the four nodes and the server run a biased flock; the page
  decodes the scene (every arrow, the leaders) and the Φ channel, misbehaves, sends a kick
  through client publish, waits for its ``command_applied``, then streams a Twist on
  leader/cmd_vel for 1 s as the Teleop panel does; the kick, the turn and its release are in
  the bag, whose frames are the engine's with exactly the applied commands, and the Φ the page
  decoded is the bag's Φ at the same stamps.
"""
from __future__ import annotations

import asyncio
import http.server
import json
import os
import re
import shutil
import signal
import struct
import subprocess
import tempfile
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

import msg_tools
from delay_vicsek_ros import make_params
from delay_vicsek_ros.engine import LeaderCommand
from delay_vicsek_ros.nodes import foxglove_server as F
from delay_vicsek_ros.nodes import interface as I
from delay_vicsek_ros.nodes.protocol import ProtocolError

from conftest import RosProcesses, new_domain_id, ros_env_for, wait_until
from test_nodes_live import B, params_files, reference_frames, statuses, stop_pipeline

tornado_websocket = pytest.importorskip("tornado.websocket")


# ---------------------------------------------------------------------------- helpers
def _varint(b: bytes, i: int) -> tuple[int, int]:
    x = s = 0
    while True:
        c = b[i]
        i += 1
        x |= (c & 0x7F) << s
        s += 7
        if c < 0x80:
            return x, i


def pb_fields(b: bytes) -> list[tuple[int, int, object]]:
    """A protobuf message's (field, wire type, value) list (bytes for length-delimited)."""
    i, out = 0, []
    while i < len(b):
        key, i = _varint(b, i)
        f, wt = key >> 3, key & 7
        if wt == 0:
            v, i = _varint(b, i)
        elif wt == 1:
            v, i = b[i:i + 8], i + 8
        elif wt == 5:
            v, i = b[i:i + 4], i + 4
        elif wt == 2:
            n, i = _varint(b, i)
            v, i = b[i:i + n], i + n
        else:
            raise ValueError(f"wire type {wt}")
        out.append((f, wt, v))
    return out


def scene_counts(b: bytes) -> dict[str, tuple[int, int, int]]:
    """entity id -> (arrows, spheres, lines) of a foxglove.SceneUpdate (entities = 2; id = 3,
    arrows = 7, spheres = 9, lines = 11)."""
    out = {}
    for f, _, ent in pb_fields(b):
        if f == 2:
            fs = pb_fields(ent)
            ident = next(v for g, _, v in fs if g == 3).decode()
            out[ident] = tuple(sum(1 for g, _, _ in fs if g == k) for k in (7, 9, 11))
    return out


def server_port(procs: RosProcesses, name: str) -> int:
    found = wait_until(lambda: re.search(r"listening on ws://127\.0\.0\.1:(\d+)", procs.log(name)),
                       60, f"{name} listening")
    return int(found.group(1))


def frame(k: int, n: int = 12) -> bytes:
    """Frame k of the probe's fake flock (stamp k s, particle i at (i, k/10), heading i/3)."""
    pos = np.stack([np.arange(n, dtype=float), np.full(n, k / 10)], axis=1)
    th = np.arange(n) / 3.0 - 2.0
    return msg_tools.encode_pose_array(pos, np.stack([np.cos(th), np.sin(th)], axis=1),
                                       k * 10**9, "world")


FAKE_FLOCK = textwrap.dedent('''
    # a fake simulator (provenance, frames at 30 Hz, some broken) and a listener on the leader
    # inputs, writing what reaches them and the server's subscriptions to flock/poses
    import json, sys, time
    import numpy as np
    import rclpy
    from geometry_msgs.msg import PoseArray, Twist
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import Empty, Float64, String
    import msg_tools
    sys.path.insert(0, sys.argv[2])
    from test_foxglove import frame
    out = open(sys.argv[1], "w", buffering=1)
    rclpy.init()
    node = rclpy.create_node("simulator")
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    prov = node.create_publisher(String, "/flock/provenance", latched)
    prov.publish(String(data=json.dumps({"run_id": "abc", "time_step_ns": 10**9, "leaders": [4],
        "params": {"record_every": 1, "delay": 0, "leader_start": 0, "n_particles": 12,
                   "periodic": True, "box_length": 20.0}})))
    poses = node.create_publisher(PoseArray, "/flock/poses", 100)
    def log(topic, value):
        out.write(json.dumps({"topic": topic, "value": value}) + "\\n")
    node.create_subscription(Float64, "/leader/kick", lambda m: log("kick", m.data), 10)
    node.create_subscription(Empty, "/leader/release", lambda m: log("release", None), 10)
    node.create_subscription(String, "/leader/command", lambda m: log("command", m.data), 10)
    node.create_subscription(Twist, "/leader/cmd_vel", lambda m: log("cmd_vel", [
        m.linear.x, m.linear.y, m.linear.z, m.angular.x, m.angular.y, m.angular.z]), 10)
    k, last = 0, None
    end = time.monotonic() + 120
    while time.monotonic() < end:
        broken = k % 7 == 0           # every 7th frame truncated, and the latest for 0.3 s
        poses.publish(frame(k)[:-8] if broken else frame(k))
        k += 1
        subs = poses.get_subscription_count()
        if subs != last:
            log("poses_subscribers", [subs, k])
            last = subs
        t = time.monotonic() + (0.3 if broken else 1 / 30)
        while time.monotonic() < t:
            rclpy.spin_once(node, timeout_sec=0.005)
''')


class Client:
    """One Foxglove WebSocket client (tornado): the server's JSON and binary messages."""

    def __init__(self, ws):
        self.ws = ws
        self.channels: dict[str, dict] = {}
        self.status: list[str] = []
        self.data: list[tuple[int, int, bytes]] = []      # (subscription, log time, payload)
        self.info = None

    @classmethod
    async def connect(cls, port: int, protocol: str = F.SUBPROTOCOL) -> "Client":
        ws = await tornado_websocket.websocket_connect(f"ws://127.0.0.1:{port}/",
                                                       subprotocols=[protocol])
        return cls(ws)

    async def pump(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                m = await asyncio.wait_for(self.ws.read_message(), end - time.monotonic())
            except asyncio.TimeoutError:
                return
            if m is None:
                raise AssertionError("the server closed the connection")
            if isinstance(m, str):
                msg = json.loads(m)
                if msg["op"] == "serverInfo":
                    self.info = msg
                elif msg["op"] == "advertise":
                    self.channels.update({c["topic"]: c for c in msg["channels"]})
                elif msg["op"] == "status":
                    self.status.append(msg["message"])
            elif m[0] == 1:
                sub, t = struct.unpack_from("<IQ", m, 1)
                self.data.append((sub, t, bytes(m[13:])))

    async def send(self, obj) -> None:
        await self.ws.write_message(obj if isinstance(obj, (str, bytes)) else json.dumps(obj),
                                    binary=isinstance(obj, bytes))

    async def publish(self, channel: int, payload: bytes | str) -> None:
        body = payload.encode() if isinstance(payload, str) else payload
        await self.send(b"\x01" + struct.pack("<I", channel) + body)


def test_input_fields_take_the_types_json_and_nothing_else():
    assert F.input_fields("std_msgs/msg/Float64", b'{"data": 1}', "k") == {"data": 1.0}
    assert F.input_fields("std_msgs/msg/Empty", b"{}", "r") == {}
    assert F.input_fields("geometry_msgs/msg/Twist", b'{"angular": {"z": -0.5}}', "v") == {
        "linear": {"x": 0.0, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": -0.5}}
    for msgtype, text, match in (
            ("std_msgs/msg/Float64", b'{"data": "1"}', "must be a number"),
            ("std_msgs/msg/Float64", b'{"data": true}', "must be a number"),
            ("std_msgs/msg/Float64", b"{}", "'data' .* is required"),
            ("std_msgs/msg/Float64", b'{"data": NaN}', "finite"),
            ("std_msgs/msg/Float64", b'{"data": 1e999}', "finite"),
            ("std_msgs/msg/Float64", b'{"data": 1, "x": 2}', "unknown fields"),
            ("std_msgs/msg/Float64", b"\xff\xfe", "UTF-8"),
            ("std_msgs/msg/Float64", b"[" * 100 + b"]" * 100, "nested deeper"),
            ("std_msgs/msg/Empty", b'{"data": 1}', "unknown fields"),
            ("std_msgs/msg/String", b'{"data": 3}', "must be a string"),
            ("geometry_msgs/msg/Twist", b'{"angular": {"w": 1}}', "unknown fields"),
            ("geometry_msgs/msg/Twist", b'{"angular": [1, 2]}', "JSON object"),
            ("std_msgs/msg/Bool", b'{"data": true}', "not a leader input")):
        with pytest.raises(ProtocolError, match=match):
            F.input_fields(msgtype, text, "leader/x")
    # every leader input has a type input_fields reads
    assert set(F.INPUTS) >= {I.LEADER_KICK, I.LEADER_RELEASE, I.LEADER_COMMAND, I.LEADER_CMD_VEL}
    for msgtype in set(F.INPUTS.values()):
        with pytest.raises(ProtocolError):
            F.input_fields(msgtype, b'{"bad": 1}', "x")


def test_server_scene_subscriptions_and_misbehaving_clients(tmp_path):
    procs = RosProcesses(ros_env_for(new_domain_id()), tmp_path / "logs")
    got = tmp_path / "flock.jsonl"
    try:
        procs.node("foxglove_server", "-p", "port:=0", "-p", "scene_rate_hz:=10.0",
                   "-p", "max_arrows:=6")
        port = server_port(procs, "foxglove_server")
        (tmp_path / "fake.py").write_text(FAKE_FLOCK)
        procs.script("fake", tmp_path / "fake.py", got, Path(__file__).parent)

        def received():
            return [json.loads(line) for line in got.read_text().splitlines()] \
                if got.exists() else []

        def subscribers():
            return [r["value"][0] for r in received() if r["topic"] == "poses_subscribers"]

        wait_until(lambda: subscribers(), 60, "the fake flock")
        asyncio.run(_session(port, procs, received, subscribers))
        assert procs.running("foxglove_server"), procs.log("foxglove_server")[-3000:]
        assert procs.stop("foxglove_server") == 0
    finally:
        procs.stop_all()
    log = (tmp_path / "logs" / "foxglove_server.log").read_text()
    assert "Traceback" not in log and "Callback failed" not in log, log[-3000:]
    summary = json.loads(re.findall(r"(\{[^\n]*\"event\": \"summary\"[^\n]*\})", log)[-1])
    assert summary["forwarded"] == {I.LEADER_KICK: 1, I.LEADER_RELEASE: 1, I.LEADER_CMD_VEL: 1}
    assert summary["scenes"] >= 3


async def _session(port, procs, received, subscribers):
    # the protocol the SDK does not speak: refused at the handshake, the server unharmed
    with pytest.raises(Exception, match="400"):
        await Client.connect(port, "foxglove.websocket.v1")
    for _ in range(3):                              # connect and vanish
        c = await Client.connect(port)
        c.ws.close()
    c = await Client.connect(port)
    await c.pump(1.0)
    assert c.info["capabilities"] == ["clientPublish", "time"]
    assert c.info["supportedEncodings"] == ["json"]
    ch = c.channels
    assert {t: (v["encoding"], v["schemaName"]) for t, v in ch.items()} == {
        "/flock/scene": ("protobuf", "foxglove.SceneUpdate"),
        "/flock/scene_tf": ("protobuf", "foxglove.FrameTransforms"),
        **{"/" + t: ("cdr", I.TOPICS[t].type) for t in F.FORWARDED}}
    assert ch["/analysis/stamped/order"]["schemaEncoding"] == "ros2msg"
    assert ch["/analysis/stamped/order"]["schema"] == \
        msg_tools.get_definition("geometry_msgs/msg/Vector3Stamped").text
    # nobody watches: no ROS subscription to flock/poses
    assert subscribers()[-1] == 0
    await c.send({"op": "subscribe", "subscriptions": [
        {"id": 1, "channelId": ch["/flock/scene"]["id"]},
        {"id": 2, "channelId": ch["/flock/poses"]["id"]}]})
    def drawn():    # the scenes so far; the latest drawn once the provenance was in (its box)
        scenes = [d for s, _, d in c.data if s == 1]
        return len(scenes) >= 5 and "box" in scene_counts(scenes[-1])

    t0 = time.monotonic()
    while not drawn() and time.monotonic() - t0 < 30:
        await c.pump(0.5)
    elapsed = time.monotonic() - t0
    assert subscribers()[-1] == 1, "no subscription while a client watches the scene"
    scenes = [(t, d) for s, t, d in c.data if s == 1]
    poses = [(t, d) for s, t, d in c.data if s == 2]
    # throttled to scene_rate_hz = 10 of the (up to) 30 frames a second
    assert 5 <= len(scenes) <= 10 * elapsed + 3 and abs(len(poses) - len(scenes)) <= 1
    # flock/poses: the bytes as published, log time = the frame's sim time (no broken one)
    for t, d in poses:
        assert t % 10**9 == 0 and (t // 10**9) % 7 and d == frame(t // 10**9)
    # the scene: max_arrows 6 of 12 particles (every 2nd) plus the leader 4 (already even);
    # one sphere under the leader; the periodic box's outline
    assert scene_counts(scenes[-1][1]) == {"flock": (6, 0, 0), "leaders": (0, 1, 0),
                                           "box": (0, 0, 1)}
    await c.send({"op": "unsubscribe", "subscriptionIds": [1, 2]})
    await c.pump(0.2)
    wait_until(lambda: subscribers()[-1] == 0, 10, "the subscription dropped after unsubscribe")

    # misbehaviour, then the valid inputs
    t_bad = time.monotonic()
    await c.send("garbage")
    await c.send(b"\x07garbage")
    await c.send({"op": "subscribe", "subscriptions": [{"id": 5, "channelId": 999}]})
    await c.publish(77, '{"data": 1.0}')                  # never advertised
    await c.send({"op": "advertise", "channels": [
        {"id": 1, "topic": "/flock/poses", "encoding": "json", "schemaName": "x"},
        {"id": 2, "topic": "/leader/kick", "encoding": "cdr",
         "schemaName": "std_msgs/msg/Float64"},
        {"id": 3, "topic": "/leader/kick", "encoding": "json",
         "schemaName": "std_msgs/msg/String"},
        {"id": 4, "topic": "/leader/kick", "encoding": "json",
         "schemaName": "std_msgs/msg/Float64"},
        {"id": 5, "topic": "leader/release", "encoding": "json",
         "schemaName": "std_msgs/Empty"},
        {"id": 6, "topic": "/leader/cmd_vel", "encoding": "json",
         "schemaName": "geometry_msgs/msg/Twist"},
        {"id": 7, "topic": "/leader/bias", "encoding": "json",     # nobody listens there
         "schemaName": "std_msgs/msg/Float64"}]})
    await c.pump(0.5)
    for chan in (1, 2, 3):
        await c.publish(chan, '{"data": 0.9}')            # refused channels: nothing goes out
    for bad in ('{"data": "x"}', '{"data": NaN}', "{", '{"data": 1, "more": 2}', "\xff",
                b'{"data": 0.5, "pad": "' + b"x" * 2_000_000 + b'"}'):
        await c.publish(4, bad)
    for _ in range(3000):                                  # a flood of wrong ones
        await c.publish(4, '{"data": [1]}')
    await c.pump(1.5)
    await c.publish(4, '{"data": 0.25}')
    await c.publish(5, "{}")
    await c.publish(6, json.dumps({"linear": {"x": 0.5}, "angular": {"z": -0.1}}))
    # (refused as well; resent while the flood's rejections may still use up the report rate)
    for _ in range(10):
        await c.publish(7, '{"data": 0.01}')
        await c.pump(1.0)
        if any("nobody subscribes" in s for s in c.status):
            break
    assert any("not a leader input" in s for s in c.status)
    assert any("encoding 'cdr'" in s for s in c.status)
    assert any("takes std_msgs/msg/Float64" in s for s in c.status)
    assert any("exceeds max_input_bytes" in s for s in c.status)
    assert any("leader/bias: nobody subscribes" in s for s in c.status)
    # reported, at a bounded rate (a full bucket, then REJECT_EVENTS_PER_S a second)
    bad_s = time.monotonic() - t_bad
    assert len(c.status) <= F.REJECT_EVENTS_PER_S * (bad_s + 2.5) + 8, (len(c.status), bad_s)
    wait_until(lambda: len(received()) >= 3 + len(subscribers()), 10, "the valid inputs")
    inputs = [(r["topic"], r["value"]) for r in received() if r["topic"] != "poses_subscribers"]
    assert inputs == [("kick", 0.25), ("release", None),
                      ("cmd_vel", [0.5, 0.0, 0.0, 0.0, 0.0, -0.1])]
    log = procs.log("foxglove_server")
    assert '"event": "dropped"' in log, "the flood's rejections are counted, not each reported"
    assert '"event": "frame_rejected"' in log                 # the truncated frames
    # the server still serves a new client
    c.ws.close()
    c2 = await Client.connect(port)
    await c2.pump(0.5)
    assert "/flock/scene" in c2.channels
    c2.ws.close()


# ------------------------------------------------------------------ headless Chromium
def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return None


class _Page(http.server.BaseHTTPRequestHandler):
    result: dict = {}
    got = threading.Event()

    def do_GET(self):  # noqa: N802
        body = (Path(__file__).parent / "foxglove_client.html").read_bytes()
        self.send_response(200)
        self.send_header("Content-Type", "text/html; charset=utf-8")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def do_POST(self):  # noqa: N802
        data = self.rfile.read(int(self.headers["Content-Length"]))
        type(self).result = json.loads(data)
        type(self).got.set()
        self.send_response(204)
        self.end_headers()

    def log_message(self, *args):
        pass


KICK, TURN = 0.75, 0.04


def _free_port() -> int:
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.mark.skipif(_chromium() is None, reason="headless browser test: install Debian's "
                    "chromium (apt-get install chromium) to run it")
def test_headless_chromium_watches_the_flock_and_kicks_the_leader(tmp_path):
    p = make_params(dict(n_particles=40, flock_diameter=5.0, speed=0.5, noise=0.1, delay=2,
                         leader_rule="bias", n_leaders=2, turn_angle=0.05, leader_start=0,
                         steps=4000, seed=9))
    bag = tmp_path / "bag"
    ros = params_files(tmp_path, p.to_dict(), {
        "/simulator": {"consumers": "analyzer,recorder", "wait_for_script": True,
                       "rate_hz": 40.0},
        "/analyzer": {"wait_for_subscribers": 1},
        # (cmd_vel_timeout 1.5 s: a loaded machine cannot stall the page's 10 Hz stream that
        # long, so exactly one turn and one release follow)
        "/leader_controller": {"lead_steps": 20, "cmd_vel_timeout": 1.5},
        "/recorder": {"output": str(bag)},
        "/foxglove_server": {"port": _free_port(), "scene_rate_hz": 20.0}})
    procs = RosProcesses(ros_env_for(new_domain_id()), tmp_path / "logs")
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Page)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    _Page.got.clear()
    browser = None
    profile = tempfile.mkdtemp(prefix="chromium-", dir=tmp_path)
    try:
        for name in ("foxglove_server", "recorder", "analyzer", "leader_controller",
                     "simulator"):
            procs.node(name, *ros)
        # (the browser starts with the nodes: the page retries until the server listens)
        port = yaml.safe_load((tmp_path / "nodes.yaml").read_text())[
            "/foxglove_server"]["ros__parameters"]["port"]
        url = (f"http://127.0.0.1:{httpd.server_port}/foxglove_client.html?port={port}"
               f"&kick={KICK}&turn={TURN}&timeout=100000")
        blog = open(tmp_path / "logs" / "chromium.log", "wb")
        browser = subprocess.Popen(
            [_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
             "--no-first-run", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", "--disable-dev-shm-usage", f"--user-data-dir={profile}", url],
            stdout=blog, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            start_new_session=True)
        assert _Page.got.wait(110), "the page posted no result; chromium log:\n" + \
            (tmp_path / "logs" / "chromium.log").read_text(errors="replace")[-3000:]
        codes = stop_pipeline(procs, ["simulator", "leader_controller", "analyzer",
                                      "foxglove_server", "recorder"])
        assert set(codes.values()) == {0}, {n: procs.log(n)[-1500:] for n in codes}
    finally:
        if browser is not None:
            try:
                os.killpg(browser.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            browser.wait(10)
        httpd.shutdown()
        procs.stop_all()
    r = _Page.result
    (tmp_path / "logs" / "page.json").write_text(json.dumps(r))     # (for a failure's reader)
    assert r["error"] is None, {k: r.get(k) for k in ("error", "protocol", "scenes", "sent",
                                                      "teleop", "applied", "serverStatus")}
    assert r["protocol"] == F.SUBPROTOCOL
    assert f"listening on ws://127.0.0.1:{port}" in (tmp_path / "logs" /
                                                    "foxglove_server.log").read_text()
    # the scene: every particle an arrow in every update; the two leaders marked from the
    # provenance on (the first scenes may come before it) until the release, none after it
    assert r["scenes"] >= 5 and set(r["arrows"]) == {p.n_particles}
    stamps = [int(s) for s in r["sceneStamps"]]
    assert stamps == sorted(stamps) and all(s % p.time_step_ns == 0 for s in stamps)
    (release,) = [e["applied_step"] for e in r["applied"] if e["command"]["rule"] == "release"]
    before = [m for t, m in zip(stamps, r["leaders"]) if t < p.stamp_ns(release)]
    assert 2 in before and set(before[before.index(2):]) == {2} and set(before) <= {0, 2}
    assert {m for t, m in zip(stamps, r["leaders"]) if t > p.stamp_ns(release + 20)} == {0}
    # the server refused the bad inputs and said so
    text = " ".join(r["serverStatus"])
    assert "not a leader input" in text and "exceeds max_input_bytes" in text
    assert "must be a number" in text and "not valid JSON" in text
    # the kick: applied by the simulator (the page saw it), and in the bag
    kicks = [e for e in r["applied"] if e["command"]["rule"] == "kick"]
    assert [e["command"]["angle"] for e in kicks] == [KICK]
    ev = statuses(bag)
    applied = [e for e in ev if e["event"] == "command_applied"]
    # then the Teleop stream: one turn of ω × time_step per step, released when it stopped
    assert [(e["command"]["rule"], e["command"]["angle"]) for e in applied] == [
        ("bias", 0.05), ("kick", KICK), ("turn", TURN * p.time_step), ("release", 0.0)]
    assert applied[1]["applied_step"] == kicks[0]["applied_step"]
    assert r["teleop"] == 10
    commands = [json.loads(m.data[8:].rstrip(b"\0").decode()) for m in
                msg_tools.BagReader(bag).messages(B(I.COMMANDS))]
    assert [c["commands"][0]["rule"] for c in commands] == ["kick", "turn", "release"]
    cmds = [LeaderCommand(e["command"]["rule"], e["command"]["angle"], e["applied_step"],
                          tuple(e["command"]["leaders"])) for e in applied]
    got = [m.data for m in msg_tools.BagReader(bag).messages(B(I.POSES))]
    assert len(got) > cmds[3].step
    assert got == reference_frames(p, cmds)[:len(got)]
    # the Φ the page decoded is the bag's, stamp for stamp
    order = {v.stamp_ns: float(v.xyz[2]) for v in (
        msg_tools.decode_vector3_stamped(m.data) for m in
        msg_tools.BagReader(bag).messages(B(I.ORDER)))}
    seen = {int(o["stamp_ns"]): o["z"] for o in r["order"]}
    assert len(seen) >= 20
    assert {t: order.get(t) for t in seen} == seen


def test_live_layout_is_current_and_names_what_the_server_serves():
    from delay_vicsek_ros.viz import foxglove_layout as FL
    from delay_vicsek_ros.viz.foxglove_scene import SCENE
    from test_docs import _leaves

    committed = Path(FL.live_layout_path()).read_text(encoding="utf-8")
    assert committed == FL.render_live(), \
        "flock_live.json is stale: run python -m delay_vicsek_ros.viz.foxglove_layout"
    layout = json.loads(committed)
    leaves = _leaves(layout["layout"])
    assert sorted(leaves) == sorted(layout["configById"]) and len(leaves) == len(set(leaves))
    c = layout["configById"]
    served = {"/" + t for t in (SCENE, *F.FORWARDED)}
    assert set(c["3D!flock"]["topics"]) == {"/" + SCENE} and c["3D!flock"]["followTf"] == \
        "flock_centre"
    for pid, cfg in c.items():
        if pid.startswith("Plot"):
            assert {s["value"].partition(".")[0] for s in cfg["paths"]} <= served
    assert c["RawMessages!status"]["topicPath"] == "/" + I.STATUS
    # the inputs: what the server accepts, with the type it takes
    pub = c["Publish!kick"]
    assert F.INPUTS[pub["topicName"][1:]] == pub["datatype"] == "std_msgs/msg/Float64"
    assert F.input_fields(pub["datatype"], pub["value"].encode(), "x") == {"data": FL.KICK}
    tele = c["Teleop!leader"]
    assert F.INPUTS[tele["topic"][1:]] == "geometry_msgs/msg/Twist"
    assert all(c["Teleop!leader"][f"{b}Button"] == {"field": "angular-z", "value": v}
               for b, v in FL.TELEOP_RATES)
    assert tele["publishRate"] > 2 / 0.5        # several messages per cmd_vel_timeout (0.5 s)
    other = json.loads(FL.render_live("/flockA"))
    assert set(other["configById"]["3D!flock"]["topics"]) == {"/flockA/flock/scene"}
    assert other["configById"]["Teleop!leader"]["topic"] == "/flockA/leader/cmd_vel"


def _doubles(msg: bytes) -> dict[int, float]:
    """field -> value of a protobuf message of doubles (proto3 leaves out zeros)."""
    return {f: struct.unpack("<d", v)[0] for f, wt, v in pb_fields(msg) if wt == 1}


def test_scene_arrows_sit_on_the_particles_along_their_headings_in_the_movies_colours():
    from delay_vicsek_ros.viz import foxglove_scene as S
    from delay_vicsek_ros.viz.render import LEADER_RGB, heading_cmap

    rng = np.random.default_rng(3)
    n, length = 9, 0.8
    pos, yaw = rng.uniform(-5, 5, (n, 2)), rng.uniform(-np.pi, np.pi, n)
    data = S.scene_update(pos, yaw, 3 * 10**9 + 7, "world", leaders=[2, 99], max_arrows=100,
                          arrow_length=length)
    ents = {next(v for g, _, v in pb_fields(e) if g == 3).decode(): pb_fields(e)
            for f, _, e in pb_fields(data) if f == 2}
    assert set(ents) == {"flock", "leaders"}                 # open space: no box
    stamp = next(v for g, _, v in ents["flock"] if g == 1)
    assert {f: v for f, _, v in pb_fields(stamp)} == {1: 3, 2: 7}
    arrows = [v for g, _, v in ents["flock"] if g == 7]
    assert len(arrows) == n
    cmap = heading_cmap()
    for i, arrow in enumerate(arrows):
        a = {f: v for f, _, v in pb_fields(arrow)}
        p = {f: v for f, _, v in pb_fields(a[1])}            # pose: position 1, orientation 2
        xyz, q = _doubles(p[1]), _doubles(p[2])
        # the arrow's middle is the particle; its yaw quaternion is the heading's
        h = np.array([np.cos(yaw[i]), np.sin(yaw[i])])
        np.testing.assert_allclose([xyz.get(1, 0.0), xyz.get(2, 0.0)] + h * length / 2, pos[i],
                                   atol=1e-12)
        np.testing.assert_allclose([q.get(3, 0.0), q.get(4, 0.0)],
                                   [np.sin(yaw[i] / 2), np.cos(yaw[i] / 2)], atol=1e-12)
        lengths = _doubles(arrow)
        assert lengths[2] + lengths[4] == pytest.approx(length)   # shaft + head
        rgba = _doubles(a[6])
        np.testing.assert_allclose([rgba.get(k, 0.0) for k in (1, 2, 3, 4)],
                                   [*cmap((yaw[i] + np.pi) / (2 * np.pi))[:3], 1.0])
    spheres = [v for g, _, v in ents["leaders"] if g == 9]
    assert len(spheres) == 1                                  # 99 is out of range
    sph = {f: v for f, _, v in pb_fields(spheres[0])}
    centre = _doubles({f: v for f, _, v in pb_fields(sph[1])}[1])
    np.testing.assert_allclose([centre[1], centre[2]], pos[2])
    colour = _doubles(sph[3])
    np.testing.assert_allclose([colour.get(k, 0.0) for k in (1, 2, 3)],
                               [c / 255 for c in LEADER_RGB])
    # a cap on the arrows: every k-th particle and the leaders
    assert S.shown_indices(10, [7], 3).tolist() == [0, 4, 7, 8]
    assert S.shown_indices(5, [1], 5).tolist() == [0, 1, 2, 3, 4]
    with pytest.raises(ValueError, match="max_arrows"):
        S.shown_indices(5, [], 0)
    # the transform: the centre of mass in open space, the box centre in a periodic box
    tf = S.centre_transform(pos, 0, "world").encode()
    (t,) = [v for f, _, v in pb_fields(tf) if f == 1]
    t = {f: v for f, _, v in pb_fields(t)}
    assert t[2] == b"world" and t[3] == b"flock_centre"
    c = _doubles(t[4])
    np.testing.assert_allclose([c.get(1, 0.0), c.get(2, 0.0)], pos.mean(axis=0))
    tf = S.centre_transform(pos, 0, "world", box_length=20.0).encode()
    (t,) = [v for f, _, v in pb_fields(tf) if f == 1]
    assert _doubles({f: v for f, _, v in pb_fields(t)}[4]) == {1: 10.0, 2: 10.0}


def _decoded(msg: bytes) -> dict:
    """A protobuf message as {field: value}, submessages decoded, doubles as floats."""
    out = {}
    for f, wt, v in pb_fields(msg):
        out[f] = struct.unpack("<d", v)[0] if wt == 1 else _decoded(v) if wt == 2 else v
    return out


def test_the_numpy_arrows_are_the_sdks_arrows():
    """viz.foxglove_scene writes the arrows with numpy, every field present; decoded with
    proto3's zero defaults they are what foxglove.messages.ArrowPrimitive encodes."""
    from foxglove.messages import ArrowPrimitive, Color, Pose, Quaternion, Vector3

    from delay_vicsek_ros.viz import foxglove_scene as S

    def filled(d: dict, shape: dict) -> dict:
        return {f: filled(d.get(f, {}), sub) if isinstance(sub, dict) else d.get(f, 0.0)
                for f, sub in shape.items()}

    shape = {1: {1: {1: 0, 2: 0, 3: 0}, 2: {1: 0, 2: 0, 3: 0, 4: 0}}, 2: 0, 3: 0, 4: 0, 5: 0,
             6: {1: 0, 2: 0, 3: 0, 4: 0}}
    rng = np.random.default_rng(1)
    xy, yaw, rgba = rng.normal(size=(5, 2)), rng.uniform(-3, 3, 5), rng.uniform(0, 1, (5, 4))
    xy[0, 0], yaw[1] = 0.0, 0.0                           # zeros: left out by the SDK
    mine = [v for f, _, v in pb_fields(S.arrows_field(xy, yaw, rgba, 0.5))]
    assert len(mine) == 5 and {f for f, _, _ in pb_fields(S.arrows_field(xy, yaw, rgba, 0.5))} \
        == {7}
    for k in range(5):
        sdk = ArrowPrimitive(
            pose=Pose(position=Vector3(x=xy[k, 0], y=xy[k, 1], z=0.0),
                      orientation=Quaternion(x=0.0, y=0.0, z=np.sin(yaw[k] / 2),
                                             w=np.cos(yaw[k] / 2))),
            shaft_length=0.3, shaft_diameter=0.06, head_length=0.2, head_diameter=0.15,
            color=Color(r=rgba[k, 0], g=rgba[k, 1], b=rgba[k, 2], a=1.0)).encode()
        assert filled(_decoded(mine[k]), shape) == filled(_decoded(sdk), shape)

