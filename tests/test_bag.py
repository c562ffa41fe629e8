"""msg_tools.bag_writer, bag_reader: rosbag2/MCAP bags that rosbags, the mcap library and
BagReader all read back, with sim-time log times, honest metadata, deterministic bytes and crash
recovery."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores, get_typestore

import msg_tools as mt
from msg_tools import BagError, BagReader, BagWriter

REPO = Path(__file__).resolve().parents[1]
STORE = get_typestore(Stores.ROS2_JAZZY)
N_AGENTS = 12
STEPS = 40
TOPICS = {
    "/flock/poses": mt.POSE_ARRAY,
    "/clock": mt.CLOCK,
    "/flock/polarization": mt.FLOAT64,
    "/flock/status": mt.STRING,
    "/flock/step": mt.INT64,
    "/flock/order": mt.FLOAT64_MULTI_ARRAY,
    "/leader/target": mt.POINT_STAMPED,
    "/flock/mean_velocity": mt.VECTOR3_STAMPED,
}


def flock(step: int, n: int = N_AGENTS) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(step)
    theta = rng.uniform(-np.pi, np.pi, n)
    return rng.uniform(0.0, 20.0, (n, 2)), np.column_stack((np.cos(theta), np.sin(theta)))


def sample_messages(steps: int = STEPS, time_step_ns: int = 10**9):
    """(topic, stamp_ns, cdr bytes, expected value) for a short run, in write order."""
    out = []
    for step in range(steps):
        stamp = step * time_step_ns
        positions, headings = flock(step)
        out += [
            ("/clock", stamp, mt.encode_clock(stamp), stamp),
            ("/flock/poses", stamp, mt.encode_pose_array(positions, headings, stamp, "world"),
             (positions, headings)),
            ("/flock/polarization", stamp, mt.encode_float64(step / steps), step / steps),
            ("/flock/step", stamp, mt.encode_int64(step), step),
            ("/flock/order", stamp, mt.encode_float64_multi_array([step, 0.5, -1.0]),
             [float(step), 0.5, -1.0]),
            ("/leader/target", stamp, mt.encode_point_stamped([step, 1.0], stamp, "world"),
             [float(step), 1.0, 0.0]),
            ("/flock/mean_velocity", stamp,
             mt.encode_vector3_stamped([0.1, step, 0.0], stamp, "world"), [0.1, float(step), 0.0]),
        ]
        if step % 10 == 0:
            out.append(("/flock/status", stamp, mt.encode_string(f"step {step} ok"),
                        f"step {step} ok"))
    return out


def write_bag(path: Path, messages=None, **kwargs) -> Path:
    messages = sample_messages() if messages is None else messages
    with BagWriter(path, chunk_size=kwargs.pop("chunk_size", 8000), **kwargs) as writer:
        for topic, msgtype in TOPICS.items():
            writer.add_topic(topic, msgtype, "transient_local" if topic == "/flock/status"
                             else "reliable_volatile")
        writer.set_custom_data("params", json.dumps({"noise": 0.1, "delay": 3}))
        writer.set_custom_data("seed", "42")
        for topic, stamp, data, _ in messages:
            writer.write(topic, stamp, data)
    return path


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    return write_bag(tmp_path_factory.mktemp("bags") / "run")


def expected_counts(messages) -> dict[str, int]:
    counts = dict.fromkeys(TOPICS, 0)
    for topic, *_ in messages:
        counts[topic] += 1
    return counts


# ------------------------------------------------------------------------------------------
# definitions


def _share_dirs() -> list[Path]:
    dirs = [Path(sys.prefix) / "share"]
    dirs += [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
             if p]
    return dirs


@pytest.mark.parametrize("msgtype", sorted(mt.MSG_DEFINITIONS))
def test_definitions_match_rosbags_and_ros_type_descriptions(msgtype):
    definition = mt.MSG_DEFINITIONS[msgtype]
    text, _ = STORE.generate_msgdef(msgtype, ros_version=2)
    assert definition.text == text
    assert definition.type_hash == STORE.hash_rihs01(msgtype)
    assert definition.encoding == "ros2msg"
    # the hash rosidl generated for the installed message package (its .json type description)
    package, _, name = msgtype.split("/")
    found = [d / package / "msg" / f"{name}.json" for d in _share_dirs()
             if (d / package / "msg" / f"{name}.json").is_file()]
    assert found, f"no type description of {msgtype} under {_share_dirs()}"
    hashes = json.loads(found[0].read_text())["type_hashes"]
    assert {"type_name": msgtype, "hash_string": definition.type_hash} in hashes


def test_get_definition_falls_back_to_rosbags():
    bool_def = mt.get_definition("std_msgs/msg/Bool")
    assert bool_def.text == "bool data\n" and bool_def.type_hash == STORE.hash_rihs01(
        "std_msgs/msg/Bool")
    assert mt.get_definition("nope_msgs/msg/Nothing") is None


# ------------------------------------------------------------------------------------------
# layout and metadata


def test_bag_layout_and_metadata_yaml(bag):
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run_0.mcap"]
    text = (bag / "metadata.yaml").read_text()
    info = yaml.safe_load(text)["rosbag2_bagfile_information"]
    assert list(info) == ["version", "storage_identifier", "duration", "starting_time",
                          "message_count", "topics_with_message_count", "compression_format",
                          "compression_mode", "relative_file_paths", "files", "custom_data",
                          "ros_distro"]
    messages = sample_messages()
    counts = expected_counts(messages)
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["ros_distro"] == "jazzy"
    assert info["message_count"] == len(messages)
    assert info["starting_time"] == {"nanoseconds_since_epoch": 0}
    assert info["duration"] == {"nanoseconds": (STEPS - 1) * 10**9}
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert info["relative_file_paths"] == ["run_0.mcap"]
    assert info["files"] == [{"path": "run_0.mcap", "starting_time": info["starting_time"],
                              "duration": info["duration"], "message_count": len(messages)}]
    assert info["custom_data"] == {"params": '{"noise": 0.1, "delay": 3}', "seed": "42"}
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert list(topics) == list(TOPICS)
    for name, entry in topics.items():
        meta = entry["topic_metadata"]
        assert entry["message_count"] == counts[name]
        assert list(meta) == ["name", "type", "serialization_format", "offered_qos_profiles",
                              "type_description_hash"]
        assert meta["type"] == TOPICS[name] and meta["serialization_format"] == "cdr"
        assert meta["type_description_hash"] == mt.MSG_DEFINITIONS[TOPICS[name]].type_hash
        (qos,) = meta["offered_qos_profiles"]
        assert list(qos) == ["history", "depth", "reliability", "durability", "deadline",
                             "lifespan", "liveliness", "liveliness_lease_duration",
                             "avoid_ros_namespace_conventions"]
        assert qos["reliability"] == "reliable" and qos["liveliness"] == "automatic"
        assert qos["durability"] == ("transient_local" if name == "/flock/status" else "volatile")
        assert qos["deadline"] == {"sec": 9223372036, "nsec": 854775807}
    # yaml-cpp style: sequences indented under their key
    assert "  topics_with_message_count:\n    - topic_metadata:\n        name: /flock/poses\n" \
        in text


def test_mcap_records_as_rosbag2_writes_them(bag):
    with open(bag / "run_0.mcap", "rb") as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = list(reader.iter_metadata())
    assert (header.profile, header.library) == ("ros2", "delay_vicsek_ros msg_tools")
    assert len(summary.chunk_indexes) > 5  # small chunks: many of them
    assert {s.name: (s.encoding, s.data.decode()) for s in summary.schemas.values()} == {
        t: ("ros2msg", mt.MSG_DEFINITIONS[t].text) for t in TOPICS.values()}
    for channel in summary.channels.values():
        assert channel.message_encoding == "cdr"
        assert summary.schemas[channel.schema_id].name == TOPICS[channel.topic]
        assert channel.metadata["topic_type_hash"] == mt.MSG_DEFINITIONS[TOPICS[channel.topic]
                                                                          ].type_hash
        (qos,) = yaml.safe_load(channel.metadata["offered_qos_profiles"])
        assert qos["history"] == "unknown" and qos["depth"] == 0
    (record,) = metadata
    assert record.name == "rosbag2"
    serialized = yaml.safe_load(record.metadata["serialized_metadata"])
    assert serialized == yaml.safe_load((bag / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]


# ------------------------------------------------------------------------------------------
# three independent readers


def _assert_value(topic, decoded, expected):
    if topic == "/flock/poses":
        positions, headings = expected
        assert np.array_equal(decoded[0], positions)
        np.testing.assert_allclose(decoded[1], headings, rtol=0, atol=1e-15)
    elif isinstance(expected, list):
        assert list(decoded) == expected
    else:
        assert decoded == expected


def test_rosbags_reads_the_bag(bag):
    messages = sample_messages()
    counts = expected_counts(messages)
    with RosbagsReader(bag) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == counts
        assert {c.topic: c.msgtype for c in reader.connections} == TOPICS
        assert reader.message_count == len(messages)
        assert reader.ros_distro == "jazzy"
        assert reader.start_time == 0 and reader.end_time == (STEPS - 1) * 10**9 + 1
        got = []
        for connection, timestamp, raw in reader.messages():
            msg = STORE.deserialize_cdr(raw, connection.msgtype)
            got.append((connection.topic, timestamp, msg))
    assert len(got) == len(messages)
    by_key = {(t, s): v for t, s, _, v in messages}
    for topic, stamp, msg in got:
        expected = by_key[topic, stamp]
        if topic == "/flock/poses":
            positions = np.array([[p.position.x, p.position.y] for p in msg.poses])
            headings = np.array([[p.orientation.w**2 - p.orientation.z**2,
                                  2 * p.orientation.w * p.orientation.z] for p in msg.poses])
            _assert_value(topic, (positions, headings), expected)
            assert msg.header.frame_id == "world"
        elif topic == "/clock":
            assert msg.clock.sec * 10**9 + msg.clock.nanosec == expected
        elif topic == "/flock/order":
            assert msg.data.tolist() == expected
        elif topic in ("/leader/target", "/flock/mean_velocity"):
            vec = msg.point if topic == "/leader/target" else msg.vector
            assert [vec.x, vec.y, vec.z] == expected
        else:
            assert msg.data == expected


def test_mcap_ros2_decoder_reads_the_bag(bag):
    messages = sample_messages()
    by_key = {(t, s): v for t, s, _, v in messages}
    seen = 0
    with open(bag / "run_0.mcap", "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for schema, channel, message, msg in reader.iter_decoded_messages(log_time_order=True):
            expected = by_key[channel.topic, message.log_time]
            assert message.publish_time == message.log_time  # sim time, both
            assert schema.name == TOPICS[channel.topic]
            if channel.topic == "/flock/poses":
                assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == message.log_time
                positions = np.array([[p.position.x, p.position.y] for p in msg.poses])
                assert np.array_equal(positions, expected[0])
            elif channel.topic == "/clock":
                assert msg.clock.sec * 10**9 + msg.clock.nanosec == expected
            elif channel.topic in ("/flock/polarization", "/flock/status", "/flock/step"):
                assert msg.data == expected
            seen += 1
    assert seen == len(messages)


def test_bag_reader_reads_the_bag(bag):
    messages = sample_messages()
    reader = BagReader(bag)
    assert reader.topics() == {t: (TOPICS[t], n) for t, n in expected_counts(messages).items()}
    assert reader.custom_data == {"params": '{"noise": 0.1, "delay": 3}', "seed": "42"}
    assert reader.check_counts() == {t: n for t, n in expected_counts(messages).items() if n}
    got = list(reader.messages())
    # log-time order, ties in write order: exactly the written sequence (stamps never decrease)
    assert [(m.topic, m.log_time_ns, m.data) for m in got] == [
        (t, s, d) for t, s, d, _ in messages]
    assert all(m.msgtype == TOPICS[m.topic] for m in got)
    for m, (_, _, _, expected) in zip(got, messages):
        decoded = mt.CODECS[m.msgtype].decode(m.data)
        if m.msgtype == mt.POSE_ARRAY:
            decoded = (decoded.positions, decoded.headings)
        elif m.msgtype in (mt.POINT_STAMPED, mt.VECTOR3_STAMPED):
            decoded = decoded.xyz.tolist()
        elif m.msgtype == mt.FLOAT64_MULTI_ARRAY:
            decoded = decoded.tolist()
        _assert_value(m.topic, decoded, expected)
    only = list(reader.messages(["/clock", "/flock/step"]))
    assert [m.log_time_ns for m in only] == sorted(2 * [s * 10**9 for s in range(STEPS)])
    with pytest.raises(BagError, match=r"topics \['/nope'\] are not in bag"):
        list(reader.messages("/nope"))


def test_read_pose_frames(bag):
    series = mt.read_pose_frames(bag)
    stamps, positions, headings = series
    assert stamps.dtype == np.int64 and stamps.tolist() == [s * 10**9 for s in range(STEPS)]
    assert positions.shape == headings.shape == (STEPS, N_AGENTS, 2)
    for step in range(STEPS):
        p, h = flock(step)
        assert np.array_equal(positions[step], p)
        np.testing.assert_allclose(headings[step], h, rtol=0, atol=1e-15)
    assert np.array_equal(stamps // 10**9, np.arange(STEPS))  # steps, with time_step_ns = 1 s
    with pytest.raises(BagError, match=r"topic '/nope' is not in bag"):
        mt.read_pose_frames(bag, "/nope")
    with pytest.raises(BagError, match=r"has type rosgraph_msgs/msg/Clock, not geometry_msgs"):
        mt.read_pose_frames(bag, "/clock")


def test_read_pose_frames_empty_and_changing_n(tmp_path):
    with BagWriter(tmp_path / "empty") as writer:
        writer.add_topic("/flock/poses", mt.POSE_ARRAY)
    stamps, positions, headings = mt.read_pose_frames(tmp_path / "empty")
    assert stamps.shape == (0,) and positions.shape == headings.shape == (0, 0, 2)
    with BagWriter(tmp_path / "grow") as writer:
        writer.add_topic("/flock/poses", mt.POSE_ARRAY)
        for step, n in enumerate((3, 3, 4)):
            writer.write("/flock/poses", step, mt.encode_pose_array(*flock(step, n), step, "w"))
    with pytest.raises(BagError, match=r"message 2 \(stamp 2 ns\) has 4 poses, but the first"):
        mt.read_pose_frames(tmp_path / "grow")


def test_log_time_is_the_given_sim_time_even_out_of_order(tmp_path):
    stamps = [5_000_000_000, 1_000_000_000, 3_000_000_000, 1_000_000_000, 0]
    with BagWriter(tmp_path / "order", chunk_size=64) as writer:
        writer.add_topic("/flock/step", mt.INT64)
        for i, stamp in enumerate(stamps):
            writer.write("/flock/step", stamp, mt.encode_int64(i))
    got = [(m.log_time_ns, mt.decode_int64(m.data)) for m in BagReader(tmp_path / "order")
           .messages()]
    assert got == sorted(((s, i) for i, s in enumerate(stamps)), key=lambda x: x[0])
    info = BagReader(tmp_path / "order").metadata
    assert info["starting_time"]["nanoseconds_since_epoch"] == 0
    assert info["duration"]["nanoseconds"] == 5_000_000_000
    recovered = BagReader(tmp_path / "order", recover=True)
    assert [m.log_time_ns for m in recovered.messages()] == sorted(stamps)


# ------------------------------------------------------------------------------------------
# chunking, compression, determinism


def test_chunks_by_size_and_by_sim_time(tmp_path):
    def chunk_ends(path):
        with open(path / f"{path.name}_0.mcap", "rb") as stream:
            return [c.message_end_time for c in make_reader(stream).get_summary().chunk_indexes]

    with BagWriter(tmp_path / "timed", flush_every_s=2.5) as writer:
        writer.add_topic("/clock", mt.CLOCK)
        for step in range(10):
            writer.write("/clock", step * 10**9, mt.encode_clock(step * 10**9))
    # a chunk ends at the first message 2.5 s (sim time) or more after its first message
    assert chunk_ends(tmp_path / "timed") == [3 * 10**9, 7 * 10**9, 9 * 10**9]
    data = mt.encode_clock(0)
    per_chunk = -(-1000 // (len(data) + 31))  # record: opcode, length, ids, 2 stamps, data
    with BagWriter(tmp_path / "sized", chunk_size=1000) as writer:
        writer.add_topic("/clock", mt.CLOCK)
        for step in range(100):
            writer.write("/clock", step, data)
    assert chunk_ends(tmp_path / "sized")[:2] == [per_chunk - 1, 2 * per_chunk - 1]


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_compressed_bags_read_everywhere(tmp_path, compression):
    path = write_bag(tmp_path / compression, compression=compression, chunk_size=50_000)
    with open(path / f"{compression}_0.mcap", "rb") as stream:
        reader = make_reader(stream)
        assert {c.compression for c in reader.get_summary().chunk_indexes} == {compression}
    assert BagReader(path).check_counts()["/flock/poses"] == STEPS
    with RosbagsReader(path) as reader:
        assert sum(1 for _ in reader.messages()) == len(sample_messages())


_DETERMINISM_SCRIPT = """
import sys
sys.path.insert(0, {repo!r})
sys.path.insert(0, {tests!r})
from pathlib import Path
from test_bag import write_bag
write_bag(Path(sys.argv[1]), compression=sys.argv[2])
"""


@pytest.mark.parametrize("compression", ["none", "zstd"])
def test_same_messages_give_identical_files(tmp_path, compression):
    """Two processes (different hash seeds, different wall-clock times) write the same bag."""
    script = _DETERMINISM_SCRIPT.format(repo=str(REPO), tests=str(REPO / "tests"))
    for run, seed in (("a", "1"), ("b", "2")):
        (tmp_path / run).mkdir()
        env = {**os.environ, "PYTHONHASHSEED": seed}
        subprocess.run([sys.executable, "-c", script, str(tmp_path / run / "bag"), compression],
                       check=True, env=env, timeout=120)
    for name in ("bag_0.mcap", "metadata.yaml"):
        first = (tmp_path / "a" / "bag" / name).read_bytes()
        assert first == (tmp_path / "b" / "bag" / name).read_bytes(), name
    # and in-process too
    write_bag(tmp_path / "c" / "bag", compression=compression)
    assert (tmp_path / "c" / "bag" / "bag_0.mcap").read_bytes() == (
        tmp_path / "a" / "bag" / "bag_0.mcap").read_bytes()


# ------------------------------------------------------------------------------------------
# crash recovery


def _last_complete_chunk_end(full: Path, cut: int) -> int | None:
    with open(full, "rb") as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    done = [c for c in chunks if c.chunk_start_offset + c.chunk_length <= cut]
    return done[-1].message_end_time if done else None


def test_truncated_file_recovers_exactly_its_complete_chunks(tmp_path):
    """Cut a finished bag's MCAP file anywhere: recovery returns exactly the messages of the
    chunks that end before the cut."""
    messages = [("/flock/step", s, mt.encode_int64(s), s) for s in range(300)]
    full = write_bag(tmp_path / "full", messages, chunk_size=500) / "full_0.mcap"
    size = full.stat().st_size
    rng = np.random.default_rng(0)
    for cut in sorted({*rng.integers(8, size - 8, 60).tolist(), 8, size - 9}):
        broken = tmp_path / f"cut{cut}"
        broken.mkdir()
        (broken / f"cut{cut}_0.mcap").write_bytes(full.read_bytes()[:cut])
        with pytest.raises(BagError, match=r"no metadata.yaml.*recover=True"):
            BagReader(broken)
        reader = BagReader(broken, recover=True)
        last = _last_complete_chunk_end(full, cut)
        expected = [] if last is None else list(range(last + 1))
        got = [m.log_time_ns for m in reader.messages()]
        assert got == expected, f"cut at {cut}"
        assert [mt.decode_int64(m.data) for m in reader.messages()] == expected
        assert reader.recovery.messages == len(expected) and not reader.recovery.complete
        assert reader.recovery.bytes_read <= cut == reader.recovery.bytes_total
        # channels are registered in the first chunk: known once it is complete
        assert reader.topics() == ({t: (TOPICS[t], len(expected) if t == "/flock/step" else 0)
                                    for t in TOPICS} if expected else {})


_KILLED_WRITER_SCRIPT = """
import sys, time
sys.path.insert(0, {repo!r})
import numpy as np
from msg_tools import BagWriter, POSE_ARRAY, encode_pose_array
writer = BagWriter(sys.argv[1], chunk_size=4096)
writer.add_topic("/flock/poses", POSE_ARRAY)
positions = np.zeros((10, 2))
headings = np.tile([1.0, 0.0], (10, 1))
deadline = time.monotonic() + 60  # never outlive a broken test
step = 0
while time.monotonic() < deadline:
    positions[:, 0] = step
    stamp = step * 1_000_000_000
    writer.write("/flock/poses", stamp, encode_pose_array(positions, headings, stamp, "world"))
    if step == 2000:
        print("written", flush=True)
    step += 1
"""


def test_killed_writer_leaves_a_recoverable_bag(tmp_path):
    path = tmp_path / "killed"
    child = subprocess.Popen([sys.executable, "-c", _KILLED_WRITER_SCRIPT.format(repo=str(REPO)),
                              str(path)], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "written"
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
        child.stdout.close()
    assert child.returncode == -signal.SIGKILL
    assert sorted(p.name for p in path.iterdir()) == ["killed_0.mcap"]  # no metadata.yaml
    with pytest.raises(BagError, match=r"has no metadata.yaml \(was its writer killed\?\)"):
        BagReader(path)
    with pytest.raises(BagError, match=r"recover=True"):
        BagReader(path / "killed_0.mcap")  # the file alone: no summary
    reader = BagReader(path, recover=True)
    k = reader.recovery.messages
    # a chunk boundary: every chunk holds the same number of these equal-sized messages, and
    # all chunks finished before message 2000 was written are there
    size = len(mt.encode_pose_array(np.zeros((10, 2)), np.tile([1.0, 0.0], (10, 1)), 0, "world"))
    per_chunk = -(-4096 // (size + 31))
    assert k % per_chunk == 0 and k >= 2001 // per_chunk * per_chunk > 0
    assert not reader.recovery.complete and reader.recovery.error
    assert reader.topics() == {"/flock/poses": (mt.POSE_ARRAY, k)}
    stamps, positions, _ = mt.read_pose_frames(path, recover=True)
    assert stamps.tolist() == [s * 10**9 for s in range(k)]  # a prefix, nothing lost inside
    assert np.array_equal(positions[:, :, 0], np.repeat(np.arange(k)[:, None], 10, 1))


def test_recover_mode_on_a_complete_bag(bag):
    reader = BagReader(bag, recover=True)
    assert reader.recovery.complete and reader.recovery.error == ""
    assert reader.recovery.bytes_read == reader.recovery.bytes_total
    assert [m[:3] for m in reader.messages()] == [m[:3] for m in BagReader(bag).messages()]
    assert reader.topics() == BagReader(bag).topics()


# ------------------------------------------------------------------------------------------
# misuse


def test_overwrite_protection(tmp_path):
    path = write_bag(tmp_path / "run", sample_messages(2))
    with pytest.raises(BagError, match=r"bag directory '.*run' already exists; .*--force"):
        BagWriter(path)
    assert BagReader(path).message_count == len(sample_messages(2))  # untouched
    with BagWriter(path, overwrite=True) as writer:
        writer.add_topic("/clock", mt.CLOCK)
        writer.write("/clock", 7, mt.encode_clock(7))
    assert BagReader(path).topics() == {"/clock": (mt.CLOCK, 1)}
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "thesis.tex").write_text("precious")
    with pytest.raises(BagError, match=r"refusing to overwrite .*not a bag directory"):
        BagWriter(tmp_path / "notes", overwrite=True)
    assert (tmp_path / "notes" / "thesis.tex").exists()
    (tmp_path / "file").write_text("x")
    with pytest.raises(BagError, match=r"it is not a directory"):
        BagWriter(tmp_path / "file", overwrite=True)


def test_abort_and_exception_remove_the_bag(tmp_path):
    writer = BagWriter(tmp_path / "aborted")
    writer.add_topic("/clock", mt.CLOCK)
    writer.write("/clock", 0, mt.encode_clock(0))
    writer.abort()
    assert not (tmp_path / "aborted").exists()
    with pytest.raises(RuntimeError, match="boom"):
        with BagWriter(tmp_path / "failed", chunk_size=10) as writer:
            writer.add_topic("/clock", mt.CLOCK)
            for step in range(50):
                writer.write("/clock", step, mt.encode_clock(step))
            raise RuntimeError("boom")
    assert not (tmp_path / "failed").exists()
    with pytest.raises(BagError, match=r"closed"):
        writer.write("/clock", 0, mt.encode_clock(0))


def test_writer_misuse(tmp_path):
    writer = BagWriter(tmp_path / "bag")
    writer.add_topic("/clock", mt.CLOCK)
    bad = [
        (lambda: writer.add_topic("/clock", mt.CLOCK), r"'/clock' was already added"),
        (lambda: writer.add_topic("flock", mt.CLOCK), r"absolute ROS name"),
        (lambda: writer.add_topic("/a b", mt.CLOCK), r"absolute ROS name"),
        (lambda: writer.add_topic("/x", "Clock"), r"msgtype must look like 'pkg/msg/Type'"),
        (lambda: writer.add_topic("/x", "nope_msgs/msg/Nothing"), r"unknown message type"),
        (lambda: writer.add_topic("/x", "my_msgs/msg/T", definition="int32 a\n"),
         r"given together"),
        (lambda: writer.add_topic("/x", mt.CLOCK, "latched"), r"unknown QoS preset 'latched'"),
        (lambda: writer.add_topic("/x", mt.CLOCK, {"depht": 5}), r"unknown QoS keys \['depht'\]"),
        (lambda: writer.add_topic("/x", mt.CLOCK, {"reliability": "sure"}),
         r"reliability='sure' is not one of"),
        (lambda: writer.add_topic("/x", mt.CLOCK, {"depth": -1}), r"depth must be an integer"),
        (lambda: writer.add_topic("/x", mt.CLOCK, {"deadline": {"sec": 1}}), r"deadline must be"),
        (lambda: writer.add_topic("/x", mt.CLOCK, 5), r"QoS must be a preset name"),
        (lambda: writer.write("/nope", 0, b"\x00\x01\x00\x00"), r"topic '/nope' was not added"),
        (lambda: writer.write("/clock", -1, mt.encode_clock(0)), r"stamp_ns=-1 is outside"),
        (lambda: writer.write("/clock", 1.0, mt.encode_clock(0)), r"integer number of nanosec"),
        (lambda: writer.write("/clock", True, mt.encode_clock(0)), r"bool"),
        (lambda: writer.write("/clock", 0, "text"), r"data must be bytes-like"),
        (lambda: writer.set_custom_data("seed", 42), r"custom_data\['seed'\] must be a str"),
        (lambda: writer.set_custom_data("", "x"), r"key must be a non-empty str"),
    ]
    for call, match in bad:
        with pytest.raises(BagError, match=match):
            call()
    writer.close()
    writer.close()  # idempotent
    assert BagReader(tmp_path / "bag").topics() == {"/clock": (mt.CLOCK, 0)}
    for kwargs, match in [({"chunk_size": 0}, r"chunk_size must be an integer >= 1"),
                          ({"compression": "gzip"}, r"compression must be one of"),
                          ({"flush_every_s": 0}, r"flush_every_s must be a finite number > 0"),
                          ({"flush_every_s": float("nan")}, r"flush_every_s")]:
        with pytest.raises(BagError, match=match):
            BagWriter(tmp_path / "other", **kwargs)
        assert not (tmp_path / "other").exists()


def test_custom_types_qos_lists_and_odd_custom_data(tmp_path):
    with BagWriter(tmp_path / "bag") as writer:
        writer.add_topic("/flag", "std_msgs/msg/Bool", [
            "transient_local", {"reliability": "best_effort", "history": "keep_last",
                                "depth": 5}])
        writer.add_topic("/mine", "my_msgs/msg/Thing", definition="int32 a\n",
                         type_hash="RIHS01_" + "ab" * 32)
        writer.write("/flag", 3, STORE.serialize_cdr(STORE.types["std_msgs/msg/Bool"](True),
                                                     "std_msgs/msg/Bool"))
        for key, value in {"yes": "no", "n": "1e3", "colon": "a: b", "empty": "",
                           "uni": "ünï\n\"q\"", "null": "~"}.items():
            writer.set_custom_data(key, value)
    reader = BagReader(tmp_path / "bag")
    assert reader.custom_data == {"yes": "no", "n": "1e3", "colon": "a: b", "empty": "",
                                  "uni": "ünï\n\"q\"", "null": "~"}
    profiles = reader.metadata["topics_with_message_count"][0]["topic_metadata"][
        "offered_qos_profiles"]
    assert [(p["durability"], p["reliability"], p["depth"]) for p in profiles] == [
        ("transient_local", "reliable", 0), ("volatile", "best_effort", 5)]
    with RosbagsReader(tmp_path / "bag") as rosbags_reader:
        (conn, stamp, raw), = list(rosbags_reader.messages(
            [c for c in rosbags_reader.connections if c.topic == "/flag"]))
        assert stamp == 3 and STORE.deserialize_cdr(raw, conn.msgtype).data is True


def test_check_counts_detects_tampered_metadata(tmp_path):
    path = write_bag(tmp_path / "run", sample_messages(3))
    meta = path / "metadata.yaml"
    meta.write_text(meta.read_text().replace("message_count: 3\n", "message_count: 4\n", 1))
    with pytest.raises(BagError, match=r"/flock/poses: metadata.yaml says 4, the bag holds 3"):
        BagReader(path).check_counts()


def test_reader_misuse(tmp_path):
    with pytest.raises(BagError, match=r"no bag at"):
        BagReader(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match=r"no metadata.yaml"):
        BagReader(tmp_path / "empty")
    with pytest.raises(BagError, match=r"holds no .mcap file"):
        BagReader(tmp_path / "empty", recover=True)
    path = write_bag(tmp_path / "run", sample_messages(2))
    (path / "run_0.mcap").rename(path / "moved.mcap")
    with pytest.raises(BagError, match=r"files listed in metadata.yaml are missing"):
        BagReader(path)
    (path / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 9}\n")
    with pytest.raises(BagError, match=r"lacks rosbag2_bagfile_information.storage_identifier"):
        BagReader(path)
    assert BagReader(path, recover=True).message_count == len(sample_messages(2))
    with pytest.raises(BagError, match=r"no metadata.yaml to check"):
        BagReader(path / "moved.mcap").check_counts()


# ------------------------------------------------------------------------------------------
# interrupts, overwrite guard, bags that lie


class _SignalOnWrite:
    """A file that sends SIGINT to this process during its ``at``-th write (after the bytes
    went out): the interrupt lands in the middle of the MCAP chunk finalisation."""

    def __init__(self, file, at: int):
        self._file, self._at, self.writes = file, at, -10**6   # armed by the test

    def write(self, data):
        n = self._file.write(data)
        self.writes += 1
        if self.writes == self._at:
            signal.raise_signal(signal.SIGINT)
        return n

    def __getattr__(self, name):
        return getattr(self._file, name)


def _reader_counts(path: Path) -> dict:
    """Messages of the bag as every reader sees them, beside metadata.yaml's count."""
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    mcap_file = path / f"{path.name}_0.mcap"
    with open(mcap_file, "rb") as stream:
        reader = make_reader(stream)
        stats = reader.get_summary().statistics.message_count
        indexed = sum(1 for _ in reader.iter_messages())
    with RosbagsReader(path) as rosbags_reader:
        rosbags_count = sum(1 for _ in rosbags_reader.messages())
    return {"metadata": meta["message_count"], "mcap statistics": stats, "mcap indexed": indexed,
            "rosbags": rosbags_count, "BagReader": sum(BagReader(path).check_counts().values())}


@pytest.mark.parametrize("at", [1, 2, 3])
def test_sigint_inside_a_chunk_write_is_held_until_the_write_is_done(tmp_path, monkeypatch, at):
    """Ctrl-C inside the MCAP chunk finalisation (its first three writes in turn): the
    KeyboardInterrupt comes after the write, and the closed bag is the same for every reader
    (before, the summary counted a chunk that the index did not hold)."""
    real_open = open
    files = []

    def open_with_signal(path, mode="r", *args, **kwargs):
        file = real_open(path, mode, *args, **kwargs)
        if str(path).endswith(".mcap") and "b" in mode and "r" not in mode:
            file = _SignalOnWrite(file, at)
            files.append(file)
        return file

    monkeypatch.setattr(mt.bag_writer, "open", open_with_signal, raising=False)
    writer = BagWriter(tmp_path / "run", chunk_size=1)     # every message ends a chunk
    writer.add_topic("/clock", mt.CLOCK)
    with pytest.raises(KeyboardInterrupt):
        for stamp in range(1, 100):
            files[0].writes = 0 if stamp == 5 else -10**6    # count the 5th message's writes
            writer.write("/clock", stamp, mt.encode_clock(stamp))
    writer.close()       # the 5th message's write was completed before the interrupt
    counts = _reader_counts(tmp_path / "run")
    assert set(counts.values()) == {5}, counts


def test_signals_outside_writes_reach_their_handler_at_once():
    """The deferral restores the handlers and delivers a held signal exactly once."""
    got = []
    previous = signal.signal(signal.SIGTERM, lambda s, f: got.append(s))
    try:
        with mt.signals.deferred_signals():
            with mt.signals.deferred_signals():
                signal.raise_signal(signal.SIGTERM)
                assert got == []
            assert got == []          # still inside the outer section
        assert got == [signal.SIGTERM]
        signal.raise_signal(signal.SIGTERM)
        assert got == [signal.SIGTERM] * 2
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_while_a_writer_is_open_signals_reach_the_handlers_installed(tmp_path):
    """The writer's forwarding handler passes signals between writes straight on, holds them
    during writes, and leaves a handler installed meanwhile in place when it closes."""
    got = []
    previous = signal.signal(signal.SIGTERM, lambda s, f: got.append(s))
    try:
        writer = BagWriter(tmp_path / "run")
        writer.add_topic("/clock", mt.CLOCK)
        signal.raise_signal(signal.SIGTERM)           # between writes: at once
        assert got == [signal.SIGTERM]
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)        # Python's default SIGINT handler
        with mt.signals.deferred_signals():
            writer.write("/clock", 1, mt.encode_clock(1))
            signal.raise_signal(signal.SIGTERM)       # inside a write section: held
            assert got == [signal.SIGTERM]
        assert got == [signal.SIGTERM] * 2
        mine = signal.signal(signal.SIGINT, signal.SIG_IGN)   # installed while open: kept
        writer.close()
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
        signal.signal(signal.SIGINT, mine)
    finally:
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, signal.default_int_handler)
    assert BagReader(tmp_path / "run").message_count == 1


def test_a_writer_closed_inside_another_handler_leaves_the_next_writer_holding_signals(tmp_path):
    """A writer opened and closed while a run's own SIGINT/SIGTERM handler is installed (what
    ``batch.record_run`` does) restores that handler and forgets it: the next writer of the
    process installs its forwarder again and holds a signal during a write."""
    got = []

    def run_handler(signum, frame):
        got.append(("run", signum))

    def user_handler(signum, frame):
        got.append(("user", signum))

    previous = signal.signal(signal.SIGTERM, run_handler)
    try:
        with BagWriter(tmp_path / "one") as w:          # close() runs inside a write section
            w.add_topic("/clock", mt.CLOCK)
            w.write("/clock", 1, mt.encode_clock(1))
        assert signal.getsignal(signal.SIGTERM) is run_handler
        signal.signal(signal.SIGTERM, user_handler)       # the run is over: another handler
        with BagWriter(tmp_path / "two") as w:
            w.add_topic("/clock", mt.CLOCK)
            with mt.signals.deferred_signals():
                w.write("/clock", 1, mt.encode_clock(1))
                signal.raise_signal(signal.SIGTERM)      # inside a write section: held
                assert got == []
            assert got == [("user", signal.SIGTERM)]     # then delivered to the current one
        assert signal.getsignal(signal.SIGTERM) is user_handler
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_a_handler_that_puts_the_forwarder_back_after_the_writer_closed_gets_python_s(tmp_path):
    """A writer opens (its forwarder replaces Python's SIGINT handler); a run installs its own
    handler and restores the one it found — the forwarder — only after the writer closed: a
    Ctrl-C then is Python's KeyboardInterrupt (the command's one line and 130), not the
    system's default action (the process killed, exit status -2). In a subprocess."""
    script = textwrap.dedent(f'''
        import signal, sys
        import msg_tools as mt
        w = mt.BagWriter({str(tmp_path / "run")!r})
        w.add_topic("/clock", mt.CLOCK)
        found = signal.signal(signal.SIGINT, lambda s, f: None)    # the run's handler
        w.write("/clock", 1, mt.encode_clock(1))
        w.close()
        signal.signal(signal.SIGINT, found)                         # the run ends
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            sys.exit(0)
        sys.exit(1)
    ''')
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60, cwd=str(Path(__file__).resolve().parents[1]))
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-2000:])


def test_overwrite_deletes_only_bags_written_here(tmp_path):
    only_mcap = tmp_path / "recordings"
    only_mcap.mkdir()
    for name in ("a.mcap", "b.mcap"):
        (only_mcap / name).write_bytes(b"\x89MCAP0\r\n precious")
    with pytest.raises(BagError, match=r"refusing to overwrite .*not a bag directory written by "
                                       r"msg_tools \(it has no metadata.yaml"):
        BagWriter(only_mcap, overwrite=True)
    assert sorted(p.name for p in only_mcap.iterdir()) == ["a.mcap", "b.mcap"]
    # a rosbag2 bag of another writer (its MCAP header names another library)
    other = write_bag(tmp_path / "other", sample_messages(2), library="ros2 bag record")
    with pytest.raises(BagError, match=r"'other_0.mcap' was not written by"):
        BagWriter(other, overwrite=True)
    # our bag with a stray file beside it
    ours = write_bag(tmp_path / "ours", sample_messages(2))
    (ours / "notes.txt").write_text("keep")
    with pytest.raises(BagError, match=r"entries its metadata.yaml does not list: \['notes.txt'\]"):
        BagWriter(ours, overwrite=True)
    (ours / "notes.txt").unlink()
    with BagWriter(ours, overwrite=True) as writer:     # recognisably ours: replaced
        writer.add_topic("/clock", mt.CLOCK)
    assert BagReader(ours).message_count == 0


def _chunk_offsets(path: Path) -> list:
    with open(path / f"{path.name}_0.mcap", "rb") as stream:
        return [(c.chunk_start_offset, c.chunk_length)
                for c in make_reader(stream).get_summary().chunk_indexes]


def test_a_flipped_bit_inside_a_chunk_is_an_error_naming_the_chunk(tmp_path):
    path = write_bag(tmp_path / "run", chunk_size=2000)
    chunks = _chunk_offsets(path)
    assert len(chunks) >= 3
    start, length = chunks[1]
    mcap_file = path / "run_0.mcap"
    data = bytearray(mcap_file.read_bytes())
    data[start + length - 100] ^= 0x10      # a bit of a message inside chunk 2
    mcap_file.write_bytes(bytes(data))
    reader = BagReader(path)                # the summary is intact: opening works
    with pytest.raises(BagError, match=rf"chunk 2 of {len(chunks)} .* is damaged: CRC mismatch"):
        reader.check_counts()
    with pytest.raises(BagError, match="CRC mismatch"):
        mt.read_pose_frames(path)
    # the recovery read stops before the damaged chunk
    rec = BagReader(path, recover=True)
    assert not rec.recovery.complete and "CRC" in rec.recovery.error


@pytest.mark.parametrize("edit, message", [
    (lambda i: i.update(message_count="abc"), r"message_count = 'abc' is not a message count"),
    (lambda i: i["topics_with_message_count"][0].update(message_count=-1),
     r"topics_with_message_count\[0\] \(/flock/poses\).message_count = -1 is not a message count"),
    (lambda i: i["files"][0].update(message_count=1.5), r"files\[0\].message_count = 1.5"),
    (lambda i: i.update(relative_file_paths="run_0.mcap"), r"is not a list of file names"),
])
def test_metadata_that_lies_is_a_one_line_error(tmp_path, edit, message):
    path = write_bag(tmp_path / "run", sample_messages(3))
    doc = yaml.safe_load((path / "metadata.yaml").read_text())
    edit(doc["rosbag2_bagfile_information"])
    (path / "metadata.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(BagError, match=message):
        BagReader(path).check_counts()
