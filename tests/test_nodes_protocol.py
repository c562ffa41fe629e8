"""nodes.protocol, nodes.interface and nodes.runtime without a ROS graph: the one defensive
parser (every hostile case that once killed a node), the typed readers, the environment, and the
interface table against docs/ros-interface.md."""
from __future__ import annotations

import json
import os
import re
import struct

import numpy as np
import pytest

import msg_tools
from delay_vicsek_ros.engine import CommandError, LeaderCommand
from delay_vicsek_ros.nodes import interface as I
from delay_vicsek_ros.nodes import protocol as P
from delay_vicsek_ros.nodes import runtime as RT

from conftest import ROOT

NINES = "9" * 400


@pytest.mark.parametrize("text, match", [
    ('{"rule": "kick", "angle": %s, "step": 1, "leaders": [0]}' % NINES, "has 400 digits"),
    ('{"rule": "kick", "angle": 1e400, "step": 1, "leaders": [0]}', "not a finite float"),
    ('{"rule": "kick", "angle": NaN, "step": 1, "leaders": [0]}', "NaN is not allowed"),
    ('{"rule": "kick", "angle": -Infinity, "step": 1, "leaders": [0]}', "-Infinity is not"),
    ('{"rule": "kick", "angle": 1, "step": %s, "leaders": [0]}' % ("1" * 5000),
     "has 5000 digits"),
    ('{"rule": "kick", "angle": 1, "step": 9223372036854775808, "leaders": [0]}',
     "out of range"),
    ("[" * 100_000 + "]" * 100_000, "nested deeper than 16"),
    ('{"a": ' * 17 + "1" + "}" * 17, "nested deeper than 16"),
    ('"1"', "must be a JSON object"),
])
def test_hostile_commands_raise_one_command_error(text, match):
    """Each of these once killed the simulator, the analyzer or the leader_controller."""
    with pytest.raises(CommandError, match=match):
        P.parse_commands(text)
    with pytest.raises(CommandError, match=match):     # the CDR bytes a raw subscription gets
        P.parse_commands(msg_tools.encode_string(text))


def test_bytes_that_are_not_a_string_message_or_too_large_are_refused():
    for data, match in ((b"\x00\x01\x00\x00\xff\xff\xff\x7f", "not a std_msgs/String"),
                        (b"\x00\x01\x00\x00\x03\x00\x00\x00\xff\xfe\x00", "not a std_msgs"),
                        (b"garbage", "not a std_msgs/String"),
                        (b"x" * (P.MAX_MESSAGE_BYTES + 1), "exceeds the limit")):
        with pytest.raises(P.ProtocolError, match=match):
            P.load_json(data, "flock/commands")
    with pytest.raises(P.ProtocolError, match="exceeds the limit"):
        P.load_json(" " * (P.MAX_MESSAGE_BYTES + 1), "x")
    assert P.load_json('{"a": [1, 2.5, "x", null, true]}', "x") == \
        {"a": [1, 2.5, "x", None, True]}
    assert P.load_json(msg_tools.encode_string('[' * 16 + ']' * 16), "x") is not None


def test_acks_carry_node_run_and_counts_and_reject_garbage():
    ack = P.Ack("/flockA/analyzer", "0a1b2c", 12, 11000)
    assert P.parse_ack(msg_tools.encode_string(P.encode_ack(ack))) == ack
    # the old form (no run id) still parses, with run ""
    assert P.parse_ack('{"frames": 3, "node": "/recorder", "stamp_ns": -1}') == \
        P.Ack("/recorder", "", 3, -1)
    for text, match in (('{"node": "/analyzer", "frames": 1e400, "stamp_ns": 0}',
                         "not a finite float"),
                        ('{"node": "/analyzer", "frames": 1.5, "stamp_ns": 0}',
                         "'frames' must be an integer"),
                        ('{"node": "/analyzer", "frames": -1, "stamp_ns": 0}',
                         "'frames' must be an integer in"),
                        ('{"node": 3, "frames": 1, "stamp_ns": 0}', "'node' must be a string"),
                        ('{"node": "/a", "frames": 1, "stamp_ns": 0, "run_id": [1]}',
                         "'run_id' must be a string"),
                        ('[1]', "a JSON object is required"),
                        ('{"x": ' * 20 + "1" + "}" * 20, "nested deeper")):
        with pytest.raises(P.ProtocolError, match=match):
            P.parse_ack(text)


def test_provenance_and_status_readers_check_what_the_nodes_use():
    good = {"run_id": "abc", "time_step_ns": 10**9,
            "params": {"record_every": 1, "delay": 2, "leader_start": 0, "n_particles": 10,
                       "frame_id": "world"}}
    assert P.parse_provenance(json.dumps(good))["run_id"] == "abc"
    for change, match in ((("time_step_ns", 0), r"'time_step_ns' must be an integer in \[1, "),
                          (("params", {}), "'record_every' must be an integer"),
                          (("params", "x"), "'params' object is required"),
                          (("run_id", 5), "'run_id' must be a string")):
        bad = dict(good, **{change[0]: change[1]})
        with pytest.raises(P.ProtocolError, match=match):
            P.parse_provenance(json.dumps(bad))
    bad = dict(good, params=dict(good["params"], delay=-1))
    with pytest.raises(P.ProtocolError, match="'delay' must be an integer in"):
        P.parse_provenance(json.dumps(bad))
    with pytest.raises(P.ProtocolError, match="a JSON object is required"):
        P.parse_status('"1"')
    with pytest.raises(P.ProtocolError, match="'event' must be a string"):
        P.parse_status('{"node": "simulator"}')
    assert P.parse_status('{"node": "s", "event": "ready"}')["event"] == "ready"


def test_long_index_lists_are_shortened_for_status_lines():
    assert P.summarize_indices([3, 1, 2]) == "3, 1, 2"
    text = P.summarize_indices(range(50))
    assert text == "50 indices: 0, 1, 2, 3, 4, 5, 6, ... 49"
    from delay_vicsek_ros.nodes.events import _short
    body = {"command": {"leaders": list(range(50)), "angle": 0.1}, "event": "x"}
    assert _short(body)["command"]["leaders"] == text
    assert _short(body)["command"]["angle"] == 0.1


def test_empty_discovery_range_counts_as_unset():
    for given, want in (({}, "LOCALHOST"), ({RT.DISCOVERY: ""}, "LOCALHOST"),
                        ({RT.DISCOVERY: "  "}, "LOCALHOST"), ({RT.DISCOVERY: "SUBNET"}, "SUBNET")):
        env = dict(given)
        RT.ensure_localhost_default(env)
        assert env[RT.DISCOVERY] == want, given


def test_a_missing_params_file_is_one_error(tmp_path):
    existing = tmp_path / "p.yaml"
    existing.write_text("{}")
    RT.check_ros_args(["x", "--ros-args", "--params-file", str(existing)])
    with pytest.raises(I.NodeError, match=r"--params-file .*nope.yaml: no such readable file"):
        RT.check_ros_args(["x", "--ros-args", "--params-file", str(tmp_path / "nope.yaml")])
    with pytest.raises(I.NodeError, match="needs a file name"):
        RT.check_ros_args(["x", "--ros-args", "--params-file"])


def test_demo_takes_an_exported_ros_domain_id():
    from delay_vicsek_ros.cli import UserError
    from delay_vicsek_ros.nodes.demo import default_domain_id

    assert default_domain_id({"ROS_DOMAIN_ID": "123"}) == 123
    assert 1 <= default_domain_id({}) <= 100
    assert 1 <= default_domain_id({"ROS_DOMAIN_ID": ""}) <= 100
    for bad in ("x", "233", "-1"):
        with pytest.raises(UserError, match=r"ROS_DOMAIN_ID=.* must be an integer in \[0, 232\]"):
            default_domain_id({"ROS_DOMAIN_ID": bad})


# ---------------------------------------------------------------------- the interface table
def _doc_rows(text: str, header: str) -> list[list[str]]:
    """The rows of the markdown table whose header line starts with ``header``."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(header))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        cells = re.split(r"(?<!\\)\|", line.strip())[1:-1]
        rows.append([c.strip() for c in cells])
    return rows


def test_the_documented_topic_table_is_the_code_table():
    text = (ROOT / "docs" / "ros-interface.md").read_text(encoding="utf-8")
    rows = _doc_rows(text, "| topic | type | QoS | from → to | rec. |")
    documented = []
    for name, msgtype, qos, direction, rec, _content in rows:
        pubs, _, subs = direction.partition(" → ")
        documented.append(I.Topic(name.strip("`"), msgtype.strip("`"), qos,
                                  tuple(p.strip() for p in pubs.split(",")),
                                  tuple(s.strip() for s in subs.split(",")), rec == "yes", ""))
    assert [t._replace(doc="") for t in I.INTERFACE] == documented
    kinds = _doc_rows(text, "| QoS | durability | depth |")
    assert {k: (int(d), dur) for k, dur, d, _ in kinds} == \
        {k: (d, dur) for k, (d, dur, _) in I.QOS_KINDS.items()}


def test_every_topic_is_relative_typed_and_has_a_qos():
    for t in I.INTERFACE:
        assert not t.name.startswith("/") and t.name == t.name.strip(), t
        assert msg_tools.get_definition(t.type) is not None, t.type
        assert t.qos in I.QOS_KINDS
    assert I.RECORDED_BY_DEFAULT == tuple(t.name for t in I.INTERFACE if t.recorded)
    # only the leader_controller subscribes to leader/* (ros2 topic pub --once meets it)
    assert all(t.subscribers == ("leader_controller",) for t in I.INTERFACE
               if t.name.startswith("leader/"))
    assert not set(I.LIVE_ANALYSIS) & set(I.RECORDED_BY_DEFAULT)
    # user-facing inputs are volatile: the default `ros2 topic pub` QoS matches
    for name in (I.COMMANDS, I.LEADER_KICK, I.LEADER_COMMAND):
        assert I.QOS_KINDS[I.TOPICS[name].qos][1] == "volatile"


def test_package_xml_declares_what_the_nodes_and_the_launch_file_import():
    import xml.etree.ElementTree as ET

    deps = {e.text for e in ET.parse(ROOT / "package.xml").getroot().iter("exec_depend")}
    for key in ("rclpy", "std_msgs", "geometry_msgs", "rosgraph_msgs", "std_srvs",
                "rcl_interfaces", "launch", "launch_ros", "ament_index_python", "python3-numpy",
                "python3-yaml", "python3-numba", "python3-scipy", "python3-matplotlib",
                "python3-tqdm", "python3-zstandard", "python3-lz4", "python3-mcap-pip",
                "python3-rosbags-pip"):
        assert key in deps, key
    # every pinned PyPI requirement (but the ROS wheels) has its exec_depend
    reqs = [line.split("==")[0].split("[")[0].strip().lower() for line in
            (ROOT / "requirements.txt").read_text().splitlines()
            if line.strip() and not line.startswith("#") and not line.startswith("ros-")]
    names = {d.removeprefix("python3-").removesuffix("-pip") for d in deps}
    for req in reqs:
        assert req.removeprefix("py") in names or req in names, req


def test_a_key_given_twice_is_refused_and_the_simulator_check_is_the_senders():
    with pytest.raises(P.ProtocolError, match="key 'angle' appears twice; give each key once"):
        P.load_json('{"rule": "kick", "angle": 0.1, "angle": 3.0, "step": 1}', "command")
    with pytest.raises(P.ProtocolError, match="key 'x' appears twice"):
        P.load_json('[{"a": {"x": 1, "x": 1}}]', "command")          # nested too
    text = P.encode_commands([LeaderCommand("kick", 0.5, 7, (0,))], "live", "lc", seq=3)
    msg = P.simulator_accepts(msg_tools.encode_string(text), 10)
    assert (msg.source, msg.node, msg.seq, msg.commands) == \
        ("live", "lc", 3, [LeaderCommand("kick", 0.5, 7, (0,))])
    with pytest.raises(CommandError, match=r"\[12\] out of range \[0, 9\]"):
        P.simulator_accepts(P.encode_commands([LeaderCommand("kick", 0.5, 7, (12,))], "live",
                                              "lc"), 10)
    # a step the controller could compute from "in" but the simulator cannot read
    with pytest.raises(P.ProtocolError, match="out of range"):
        P.simulator_accepts(P.encode_commands([LeaderCommand("kick", 0.5, 2**63 + 4, (0,))],
                                              "live", "lc"), 10)
    with pytest.raises(CommandError, match="unknown command message keys"):
        P.simulator_accepts('{"commands": [], "sauce": 1}', 10)


def test_a_provenance_frame_id_no_header_can_carry_is_refused():
    prov = {"run_id": "abc", "time_step_ns": 1, "params": {
        "record_every": 1, "delay": 0, "leader_start": 0, "n_particles": 3}}
    for fid in ("\ud800", "a\x00b"):
        text = json.dumps(dict(prov, params=dict(prov["params"], frame_id=fid)))
        with pytest.raises(P.ProtocolError, match="frame_id"):
            P.parse_provenance(text)


def test_a_run_binding_takes_each_clock_value_once_in_order():
    """The recorder's clock: each value once and in increasing order (a second writer's copy of
    the value just taken, the same bytes, is refused as foreign), whatever frames were taken
    before it — the executor takes the clock and the frames, two topics, in either order — and,
    while another writer is on the clock topic, only the next value."""
    from types import SimpleNamespace

    from delay_vicsek_ros.nodes.identity import Foreign, RunBinding

    class Status:
        def throttled(self, *args, **fields):
            pass

    s = 10**9
    binding = RunBinding(None, Status(), follow=False)
    binding.expect(5, "world", s, 1, 100)
    frame = msg_tools.encode_pose_array(np.zeros((5, 2)), np.ones((5, 2)), 0, "world")
    binding.clock(0)
    binding.clock(s)
    with pytest.raises(Foreign, match="not after the run's last clock"):
        binding.clock(s)
    binding.clock(2 * s)
    with pytest.raises(Foreign, match="not on the run's frame grid"):
        binding.clock(2 * s + 1)
    for k in range(3, 9):        # the frames of steps 3..8 are taken before their clocks
        binding.frame(frame[:4] + struct.pack("<iI", k, 0) + frame[12:])
    for k in range(3, 9):
        binding.clock(k * s)
    with pytest.raises(Foreign, match="not after the run's last clock"):
        binding.clock(5 * s)
    binding.matched("/clock", SimpleNamespace(current_count=2, total_count=2), clock=True)
    with pytest.raises(Foreign, match="not the run's next clock"):
        binding.clock(11 * s)
    binding.clock(9 * s)
    binding.matched("/clock", SimpleNamespace(current_count=1, total_count=2), clock=True)
    binding.clock(11 * s)
    assert binding.conflicts["publisher"] == 1


_MALLINFO = r"""
import ctypes, sys
class Info(ctypes.Structure):
    _fields_ = [(f, ctypes.c_size_t) for f in ("arena", "ordblks", "smblks", "hblks", "hblkhd",
                                                "usmblks", "fsmblks", "uordblks", "fordblks",
                                                "keepcost")]
libc = ctypes.CDLL(None)
libc.mallinfo2.restype = Info
if sys.argv[1] == "keep":
    from delay_vicsek_ros.nodes.runtime import keep_freed_memory
    assert keep_freed_memory()
frame = bytearray(6 << 20)
mapped = libc.mallinfo2().hblkhd
del frame
print(mapped, libc.mallinfo2().fordblks)
"""


def test_a_node_keeps_a_freed_frame_in_its_heap():
    """keep_freed_memory (every node's main calls it): a 6 MB block (a frame of N = 10⁵ is
    5.6 MB) comes from the heap and stays there when freed, for the next frame; glibc's default
    maps it and hands it back to the kernel at once. A user's own MALLOC_* setting wins."""
    import ctypes
    import subprocess
    import sys

    if not hasattr(ctypes.CDLL(None), "mallinfo2"):
        pytest.skip("not glibc >= 2.33 (no mallinfo2)")
    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    env["PYTHONPATH"] = str(ROOT)
    out = {}
    for mode in ("default", "keep"):
        text = subprocess.run([sys.executable, "-c", _MALLINFO, mode], env=env, check=True,
                              capture_output=True, text=True).stdout
        out[mode] = [int(v) for v in text.split()]
    mapped, free = out["default"]
    assert mapped >= 6 << 20 and free < 6 << 20          # mapped, then unmapped
    mapped, free = out["keep"]
    assert mapped < 6 << 20 <= free                      # from the heap, and kept there
    assert not RT.keep_freed_memory({"MALLOC_TRIM_THRESHOLD_": "0"})
