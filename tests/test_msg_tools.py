"""msg_tools.cdr: bytes equal to rclpy's serialization, exact round trips, every misuse raises.

Oracles: ``rclpy.serialization.serialize_message`` / ``deserialize_message`` (the real ROS 2
Jazzy type support) and rosbags' pure-Python CDR serializer. rclpy leaves alignment padding
*uninitialised*, so its bytes are compared with ours everywhere except at padding positions,
which are derived here from the CDR rules and where ours must be zero.
"""

from __future__ import annotations

import math
import timeit

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PointStamped, Pose, PoseArray, Quaternion, Vector3Stamped
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Float64MultiArray, Header, Int64, MultiArrayDimension, String

import msg_tools as mt
from msg_tools import MsgError

STORE = get_typestore(Stores.ROS2_JAZZY)
FRAMES = ["", "w", "wo", "wor", "worl", "world", "world1", "world12", "world123", "ünïcødé"]
STAMPS = [0, 1, 999_999_999, 1_000_000_000, 123_456_789_012, mt.STAMP_NS_MAX, mt.STAMP_NS_MIN,
          -1]


# ------------------------------------------------------------------------------------------
# helpers


def align(offset: int, size: int) -> int:
    return -(-offset // size) * size


def time_msg(stamp_ns: int) -> Time:
    sec, nanosec = divmod(stamp_ns, 10**9)
    return Time(sec=sec, nanosec=nanosec)


def header_padding(frame_id: str, next_alignment: int) -> list[int]:
    """Absolute positions of the padding after a Header followed by a field of that alignment
    (offsets relative to the byte after the 4-byte encapsulation header)."""
    end = 8 + 4 + len(frame_id.encode()) + 1
    return [4 + i for i in range(end, align(end, next_alignment))]


def pose_array_padding(frame_id: str, n: int) -> list[int]:
    end = 8 + 4 + len(frame_id.encode()) + 1
    count_at = align(end, 4)
    pads = list(range(end, count_at))
    if n:
        pads += range(count_at + 4, align(count_at + 4, 8))
    return [4 + i for i in pads]


def assert_same_cdr(ours: bytes, reference: bytes, padding: list[int]) -> None:
    """Byte-identical except where rclpy left padding uninitialised; ours pads with zeros."""
    assert isinstance(ours, bytes)
    assert len(ours) == len(reference)
    assert ours[:4] == b"\x00\x01\x00\x00"
    padding = set(padding)
    assert all(ours[i] == 0 for i in padding)
    differing = [i for i in range(len(ours)) if ours[i] != reference[i]]
    assert set(differing) <= padding, f"non-padding bytes differ at {differing}"


def yaw_quaternion_python(hx: float, hy: float) -> tuple[float, float]:
    """The documented half-angle formula in plain Python floats (IEEE: same bits as numpy)."""
    r = math.sqrt(hx * hx + hy * hy)
    u = r + abs(hx)
    norm = math.sqrt(u * u + hy * hy)
    if hx < 0.0:
        return math.copysign(u, hy) / norm, abs(hy) / norm
    return hy / norm, u / norm


def random_flock(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-50.0, 50.0, size=(n, 2))
    theta = rng.uniform(-np.pi, np.pi, size=n)
    headings = np.column_stack((np.cos(theta), np.sin(theta)))
    return positions, headings


def pose_array_msg(positions, quaternions_zw, stamp_ns, frame_id) -> PoseArray:
    msg = PoseArray(header=Header(stamp=time_msg(stamp_ns), frame_id=frame_id))
    msg.poses = [
        Pose(position=Point(x=float(x), y=float(y), z=0.0),
             orientation=Quaternion(x=0.0, y=0.0, z=float(z), w=float(w)))
        for (x, y), (z, w) in zip(positions, quaternions_zw)
    ]
    return msg


# ------------------------------------------------------------------------------------------
# PoseArray


@pytest.mark.parametrize("n", [0, 1, 7, 1000])
@pytest.mark.parametrize("frame_id", FRAMES)
def test_pose_array_bytes_equal_rclpy(n, frame_id):
    stamp_ns = STAMPS[(n + len(frame_id)) % len(STAMPS)]
    positions, headings = random_flock(n, seed=n * 31 + len(frame_id))
    ours = mt.encode_pose_array(positions, headings, stamp_ns, frame_id)
    quats = [yaw_quaternion_python(hx, hy) for hx, hy in headings]
    msg = pose_array_msg(positions, quats, stamp_ns, frame_id)
    assert_same_cdr(ours, serialize_message(msg), pose_array_padding(frame_id, n))
    assert deserialize_message(ours, PoseArray) == msg
    # second oracle, deterministic zero padding: rosbags' serializer
    assert ours == STORE.serialize_cdr(STORE.deserialize_cdr(ours, mt.POSE_ARRAY), mt.POSE_ARRAY)


@pytest.mark.parametrize("stamp_ns", STAMPS)
def test_pose_array_stamp_split(stamp_ns):
    positions, headings = random_flock(3, seed=1)
    msg = deserialize_message(mt.encode_pose_array(positions, headings, stamp_ns, "world"),
                              PoseArray)
    assert msg.header.stamp.sec == stamp_ns // 10**9
    assert msg.header.stamp.nanosec == stamp_ns % 10**9
    assert mt.decode_pose_array(serialize_message(msg)).stamp_ns == stamp_ns


@pytest.mark.parametrize("n", [0, 1, 7, 1000])
@pytest.mark.parametrize("frame_id", ["", "wor", "world", "ünïcødé"])
def test_decode_rclpy_pose_array(n, frame_id):
    """A PoseArray from a foreign publisher (quaternion by libm sin/cos of atan2)."""
    positions, headings = random_flock(n, seed=7 + n)
    quats = [(math.sin(math.atan2(hy, hx) / 2), math.cos(math.atan2(hy, hx) / 2))
             for hx, hy in headings]
    data = serialize_message(pose_array_msg(positions, quats, 42_000_000_017, frame_id))
    frame = mt.decode_pose_array(data)
    assert frame.stamp_ns == 42_000_000_017 and frame.frame_id == frame_id
    assert frame.positions.shape == frame.headings.shape == (n, 2) and frame.yaw.shape == (n,)
    assert np.array_equal(frame.positions, positions)
    np.testing.assert_allclose(frame.headings, headings, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.hypot(*frame.headings.T), 1.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(frame.yaw, np.arctan2(headings[:, 1], headings[:, 0]), rtol=0,
                               atol=1e-15)
    # memoryview and bytearray inputs; positions are a read-only zero-copy view
    assert np.array_equal(mt.decode_pose_array(memoryview(data)).positions, positions)
    assert np.array_equal(mt.decode_pose_array(bytearray(data)).headings, frame.headings)
    if n:
        assert not frame.positions.flags.writeable
        assert np.shares_memory(frame.positions, np.frombuffer(data, np.uint8))


def test_pose_array_round_trip_exact_and_unnormalised_headings():
    positions, headings = random_flock(500, seed=3)
    scale = np.random.default_rng(4).uniform(1e-3, 1e3, size=(500, 1))
    frame = mt.decode_pose_array(mt.encode_pose_array(positions, headings * scale, 5, "w"))
    assert np.array_equal(frame.positions, positions)
    np.testing.assert_allclose(frame.headings, headings, rtol=0, atol=1e-15)


def test_yaw_quaternion_matches_trigonometry_and_edge_angles():
    rng = np.random.default_rng(5)
    theta = np.concatenate([rng.uniform(-np.pi, np.pi, 5000),
                            [0.0, np.pi / 2, -np.pi / 2, np.pi - 1e-12, -np.pi + 1e-12]])
    headings = np.column_stack((np.cos(theta), np.sin(theta)))
    z, w = mt.yaw_quaternion(headings)
    libm = np.array([(math.sin(math.atan2(y, x) / 2), math.cos(math.atan2(y, x) / 2))
                     for x, y in headings])
    np.testing.assert_allclose(z, libm[:, 0], rtol=0, atol=4e-16)
    np.testing.assert_allclose(w, libm[:, 1], rtol=0, atol=4e-16)
    assert np.all(w >= 0.0)
    # exactly reproducible in plain Python floats
    assert [(float(a), float(b)) for a, b in zip(z, w)] == [
        yaw_quaternion_python(x, y) for x, y in headings]
    # θ = ±π: atan2(±0, -1) = ±π, quaternion (0, 0, ±1, 0) exactly
    z, w = mt.yaw_quaternion(np.array([[-1.0, 0.0], [-1.0, -0.0], [1.0, 0.0], [0.0, 2.0]]))
    assert z[:3].tolist() == [1.0, -1.0, 0.0] and w[:3].tolist() == [0.0, 0.0, 1.0]
    assert z[3] == pytest.approx(math.sqrt(0.5), abs=2e-16) == w[3]


def test_encoded_quaternions_are_the_formula_bit_for_bit_at_every_scale():
    """The encoder's compiled loop computes the documented half-angle formula with the same
    exactly rounded operations as plain Python floats: the same bits for headings of any scale
    and sign (signed zeros, axes, ±π, subnormal and near-overflow squared norms), whatever size the
    previous message had (the encoder keeps its buffer between messages)."""
    rng = np.random.default_rng(11)
    special = [(1.0, 0.0), (-1.0, 0.0), (-1.0, -0.0), (0.0, 1.0), (0.0, -1.0), (-0.0, 2.0),
               (1e-160, 0.0), (-1e-160, 1e-160), (1e150, -1e150), (-1e-150, 3e-160)]
    scale = 10.0 ** rng.integers(-150, 150, size=(4000, 1))
    headings = np.vstack([special, rng.normal(size=(4000, 2)) * scale])
    positions = rng.uniform(-1e3, 1e3, size=headings.shape)
    for n in (len(headings), 7, len(headings)):
        data = mt.encode_pose_array(positions[:n], headings[:n], 3, "world")
        poses = np.frombuffer(data, dtype="<f8", offset=len(data) - 56 * n).reshape(n, 7)
        assert [tuple(map(float, q)) for q in poses[:, 5:]] == [
            yaw_quaternion_python(float(x), float(y)) for x, y in headings[:n]]
        assert np.array_equal(poses[:, :2], positions[:n]) and not poses[:, 2:5].any()
        assert np.signbit(poses[:, 2:5]).sum() == 0


def test_encode_pose_array_yaw_agrees_with_headings():
    positions, headings = random_flock(200, seed=8)
    theta = np.arctan2(headings[:, 1], headings[:, 0])
    by_yaw = mt.decode_pose_array(mt.encode_pose_array_yaw(positions, theta, 9, "world"))
    by_heading = mt.decode_pose_array(mt.encode_pose_array(positions, headings, 9, "world"))
    assert np.array_equal(by_yaw.positions, by_heading.positions)
    np.testing.assert_allclose(by_yaw.headings, by_heading.headings, rtol=0, atol=1e-15)
    # yaw outside (−π, π] is the same heading
    wrapped = mt.decode_pose_array(mt.encode_pose_array_yaw(positions, theta + 4 * np.pi, 9, "w"))
    np.testing.assert_allclose(wrapped.headings, headings, rtol=0, atol=1e-14)


def test_pose_array_codec_speed():
    positions, headings = random_flock(1000, seed=9)
    data = mt.encode_pose_array(positions, headings, 10**9, "world")
    encode = min(timeit.repeat(lambda: mt.encode_pose_array(positions, headings, 10**9, "world"),
                               number=20, repeat=15)) / 20
    decode = min(timeit.repeat(lambda: mt.decode_pose_array(data), number=20, repeat=15)) / 20
    assert encode < 0.2e-3, f"encode takes {encode * 1e6:.0f} µs at N = 1000"
    assert decode < 0.2e-3, f"decode takes {decode * 1e6:.0f} µs at N = 1000"


# ------------------------------------------------------------------------------------------
# small codecs


@pytest.mark.parametrize("text", ["", "a", "ab", "abc", "abcd", "héllo wörld", "x" * 257])
def test_string(text):
    ours = mt.encode_string(text)
    assert_same_cdr(ours, serialize_message(String(data=text)), [])
    assert mt.decode_string(serialize_message(String(data=text))) == text
    assert deserialize_message(ours, String).data == text


@pytest.mark.parametrize("value", [0.0, -0.0, 1.5, -1e-300, 1e300, math.pi, np.float32(0.25),
                                   3, math.inf, -math.inf])
def test_float64(value):
    ours = mt.encode_float64(value)
    assert_same_cdr(ours, serialize_message(Float64(data=float(value))), [])
    decoded = mt.decode_float64(serialize_message(Float64(data=float(value))))
    assert decoded == float(value) and math.copysign(1, decoded) == math.copysign(1, value)


def test_float64_nan_round_trip():
    assert math.isnan(mt.decode_float64(mt.encode_float64(math.nan)))
    assert math.isnan(deserialize_message(mt.encode_float64(math.nan), Float64).data)


@pytest.mark.parametrize("value", [0, 1, -2, 2**63 - 1, -(2**63), np.int64(-7), np.uint8(200)])
def test_int64(value):
    ours = mt.encode_int64(value)
    assert_same_cdr(ours, serialize_message(Int64(data=int(value))), [])
    assert mt.decode_int64(serialize_message(Int64(data=int(value)))) == int(value)


@pytest.mark.parametrize("n", [0, 1, 2, 5, 1000])
def test_float64_multi_array(n):
    values = np.random.default_rng(n).normal(size=n)
    ours = mt.encode_float64_multi_array(values)
    reference = serialize_message(Float64MultiArray(data=values.tolist()))
    assert_same_cdr(ours, reference, [16, 17, 18, 19])  # data aligned to 8, even when empty
    assert len(ours) == 20 + 8 * n
    decoded = mt.decode_float64_multi_array(reference)
    assert np.array_equal(decoded, values) and decoded.dtype == np.float64
    assert np.array_equal(deserialize_message(ours, Float64MultiArray).data, values)


def test_float64_multi_array_other_writers():
    # rosbags omits the padding of an empty float64[] (16 bytes); we decode that too ...
    empty = STORE.serialize_cdr(
        STORE.types[mt.FLOAT64_MULTI_ARRAY](STORE.types["std_msgs/msg/MultiArrayLayout"]([], 0),
                                            np.empty(0)), mt.FLOAT64_MULTI_ARRAY)
    assert len(empty) == 16 and mt.decode_float64_multi_array(empty).shape == (0,)
    # ... but rosbags rejects the 20 bytes rclpy (and so ros2 bag record) writes: a rosbags trap
    with pytest.raises(Exception, match="size mismatch"):
        STORE.deserialize_cdr(serialize_message(Float64MultiArray()), mt.FLOAT64_MULTI_ARRAY)
    # a non-empty layout is parsed and skipped
    msg = Float64MultiArray(data=[1.0, 2.0, 3.0, 4.0])
    msg.layout.dim = [MultiArrayDimension(label="rows", size=2, stride=4),
                      MultiArrayDimension(label="cols", size=2, stride=2)]
    msg.layout.data_offset = 0
    assert mt.decode_float64_multi_array(serialize_message(msg)).tolist() == [1.0, 2.0, 3.0, 4.0]


@pytest.mark.parametrize("stamp_ns", STAMPS)
def test_clock(stamp_ns):
    ours = mt.encode_clock(stamp_ns)
    reference = serialize_message(Clock(clock=time_msg(stamp_ns)))
    assert_same_cdr(ours, reference, [])
    assert mt.decode_clock(reference) == stamp_ns


@pytest.mark.parametrize("frame_id", FRAMES)
@pytest.mark.parametrize("kind", ["vector3", "point"])
def test_stamped_vectors(frame_id, kind):
    stamp_ns = 7_000_000_123
    xyz = np.array([1.25, -2.5e-7, 3e8])
    if kind == "vector3":
        ours = mt.encode_vector3_stamped(xyz, stamp_ns, frame_id)
        msg = Vector3Stamped(header=Header(stamp=time_msg(stamp_ns), frame_id=frame_id))
        msg.vector.x, msg.vector.y, msg.vector.z = xyz.tolist()
        cls, decode = Vector3Stamped, mt.decode_vector3_stamped
    else:
        ours = mt.encode_point_stamped(xyz, stamp_ns, frame_id)
        msg = PointStamped(header=Header(stamp=time_msg(stamp_ns), frame_id=frame_id))
        msg.point.x, msg.point.y, msg.point.z = xyz.tolist()
        cls, decode = PointStamped, mt.decode_point_stamped
    reference = serialize_message(msg)
    assert_same_cdr(ours, reference, header_padding(frame_id, 8))
    assert deserialize_message(ours, cls) == msg
    decoded = decode(reference)
    assert decoded.stamp_ns == stamp_ns and decoded.frame_id == frame_id
    assert np.array_equal(decoded.xyz, xyz)


def test_stamped_vector_2d_means_z_zero():
    decoded = mt.decode_point_stamped(mt.encode_point_stamped([3.0, 4.0], 0, "world"))
    assert decoded.xyz.tolist() == [3.0, 4.0, 0.0]


def test_codec_registry_covers_definitions():
    assert set(mt.CODECS) == set(mt.MSG_DEFINITIONS)
    samples = {
        mt.POSE_ARRAY: lambda c: c.encode(*random_flock(2, 0), 5, "world"),
        mt.STRING: lambda c: c.encode("hi"),
        mt.FLOAT64: lambda c: c.encode(2.5),
        mt.INT64: lambda c: c.encode(-3),
        mt.FLOAT64_MULTI_ARRAY: lambda c: c.encode([1.0, 2.0]),
        mt.CLOCK: lambda c: c.encode(10**9 + 5),
        mt.VECTOR3_STAMPED: lambda c: c.encode([1.0, 2.0, 3.0], 5, "w"),
        mt.POINT_STAMPED: lambda c: c.encode([1.0, 2.0, 3.0], 5, "w"),
    }
    for msgtype, codec in mt.CODECS.items():
        data = samples[msgtype](codec)
        assert codec.msgtype == msgtype
        # the bytes are that type for rosbags' typestore too, and re-serialize to themselves
        assert STORE.serialize_cdr(STORE.deserialize_cdr(data, msgtype), msgtype) == data
        codec.decode(data)


# ------------------------------------------------------------------------------------------
# misuse

GOOD_POS, GOOD_HEAD = random_flock(3, seed=11)
BAD_INPUTS = [
    (lambda: mt.encode_pose_array(np.zeros((3, 3)), GOOD_HEAD, 0, "w"), r"positions.*\(N, 2\)"),
    (lambda: mt.encode_pose_array(np.zeros(6), GOOD_HEAD, 0, "w"), r"positions.*\(N, 2\)"),
    (lambda: mt.encode_pose_array(GOOD_POS, GOOD_HEAD[:2], 0, "w"), r"headings.*\(3, 2\)"),
    (lambda: mt.encode_pose_array(GOOD_POS, GOOD_HEAD.T, 0, "w"), r"headings.*\(N, 2\)"),
    (lambda: mt.encode_pose_array([[0.0, math.nan]], [[1.0, 0.0]], 0, "w"),
     r"positions must be finite; row 0"),
    (lambda: mt.encode_pose_array([[0.0, 0.0], [math.inf, 0]], [[1.0, 0.0]] * 2, 0, "w"),
     r"positions must be finite; row 1"),
    (lambda: mt.encode_pose_array(GOOD_POS, [[1, 0], [0, math.nan], [1, 0]], 0, "w"),
     r"headings must be finite; row 1"),
    (lambda: mt.encode_pose_array(GOOD_POS, [[1, 0], [1, 0], [0, 0]], 0, "w"),
     r"non-zero unit vectors; row 2"),
    (lambda: mt.encode_pose_array(GOOD_POS, GOOD_HEAD * 1e200, 0, "w"), r"non-zero unit"),
    (lambda: mt.encode_pose_array([["a", "b"]], [[1, 0]], 0, "w"), r"positions.*real numbers"),
    (lambda: mt.encode_pose_array(GOOD_POS, GOOD_HEAD, 0, "wo\x00rld"), r"frame_id.*NUL"),
    (lambda: mt.encode_pose_array(GOOD_POS, GOOD_HEAD, 0, b"world"), r"frame_id must be a str"),
    (lambda: mt.encode_pose_array(GOOD_POS, GOOD_HEAD, 0, "\ud800"), r"frame_id.*UTF-8"),
    (lambda: mt.encode_pose_array(GOOD_POS, GOOD_HEAD, 2**31 * 10**9, "w"),
     r"stamp_ns=2147483648000000000 gives sec=2147483648, outside the int32 range"),
    (lambda: mt.encode_pose_array(GOOD_POS, GOOD_HEAD, mt.STAMP_NS_MIN - 1, "w"), r"int32 range"),
    (lambda: mt.encode_pose_array(GOOD_POS, GOOD_HEAD, 1.5e9, "w"), r"stamp_ns must be an int"),
    (lambda: mt.encode_pose_array(GOOD_POS, GOOD_HEAD, True, "w"), r"stamp_ns.*bool"),
    (lambda: mt.encode_pose_array_yaw(GOOD_POS, [0.0, 1.0], 0, "w"), r"yaw must have shape \(3,"),
    (lambda: mt.encode_pose_array_yaw(GOOD_POS, [0.0, 1.0, math.nan], 0, "w"),
     r"yaw must be finite; element 2"),
    (lambda: mt.encode_string("a\x00b"), r"String.data.*NUL"),
    (lambda: mt.encode_string(5), r"String.data must be a str"),
    (lambda: mt.encode_float64("1.0"), r"Float64.data must be a real number"),
    (lambda: mt.encode_float64(True), r"Float64.data must be a real number"),
    (lambda: mt.encode_int64(1.0), r"Int64.data must be an integer"),
    (lambda: mt.encode_int64(False), r"Int64.data.*bool"),
    (lambda: mt.encode_int64(2**63), r"Int64.data=9223372036854775808 is outside"),
    (lambda: mt.encode_float64_multi_array(np.zeros((2, 2))), r"must be 1-D, got shape \(2, 2\)"),
    (lambda: mt.encode_float64_multi_array(["x"]), r"real numbers"),
    (lambda: mt.encode_clock(-(2**31) * 10**9 - 1), r"int32 range"),
    (lambda: mt.encode_clock("0"), r"stamp_ns must be an integer"),
    (lambda: mt.encode_vector3_stamped([1.0, 2.0, 3.0, 4.0], 0, "w"), r"shape \(3,\) or \(2,\)"),
    (lambda: mt.encode_point_stamped([1.0, 2.0], 0, "a\x00"), r"frame_id.*NUL"),
    (lambda: mt.yaw_quaternion(np.zeros(4)), r"headings must have shape \(N, 2\)"),
]


@pytest.mark.parametrize("call, match", BAD_INPUTS)
def test_encode_misuse_raises(call, match):
    with pytest.raises(MsgError, match=match):
        call()


def test_msg_error_is_value_error():
    assert issubclass(MsgError, ValueError) and issubclass(mt.BagError, ValueError)


def _valid_messages() -> dict[str, tuple[bytes, object]]:
    positions, headings = random_flock(3, seed=12)
    return {
        "pose_array": (mt.encode_pose_array(positions, headings, 10**9, "world"),
                       mt.decode_pose_array),
        "string": (mt.encode_string("hello"), mt.decode_string),
        "float64": (mt.encode_float64(1.0), mt.decode_float64),
        "int64": (mt.encode_int64(1), mt.decode_int64),
        "multi_array": (mt.encode_float64_multi_array([1.0, 2.0]), mt.decode_float64_multi_array),
        "clock": (mt.encode_clock(5), mt.decode_clock),
        "vector3": (mt.encode_vector3_stamped([1, 2, 3], 5, "map"), mt.decode_vector3_stamped),
        "point": (mt.encode_point_stamped([1, 2, 3], 5, "map"), mt.decode_point_stamped),
    }


@pytest.mark.parametrize("name", sorted(_valid_messages()))
def test_every_truncation_raises(name):
    data, decode = _valid_messages()[name]
    decode(data)
    for cut in range(len(data)):
        with pytest.raises(MsgError, match=r"truncated|encapsulation|length 0"):
            decode(data[:cut])


@pytest.mark.parametrize("name", sorted(_valid_messages()))
def test_trailing_garbage_and_big_endian_raise(name):
    data, decode = _valid_messages()[name]
    decode(data + b"\x00" * 7)  # up to 7 bytes of padding are tolerated
    with pytest.raises(MsgError, match=r"8 unexpected bytes after the end"):
        decode(data + b"\x00" * 8)
    with pytest.raises(MsgError, match=r"not little-endian plain CDR"):
        decode(b"\x00\x00\x00\x00" + data[4:])


def test_random_garbage_raises_only_msg_error():
    rng = np.random.default_rng(13)
    decoders = [decode for _, decode in _valid_messages().values()]
    for _ in range(400):
        size = int(rng.integers(4, 80))
        data = b"\x00\x01\x00\x00" + rng.integers(0, 256, size - 4, dtype=np.uint8).tobytes()
        for decode in decoders:
            try:
                decode(data)
            except MsgError:
                pass


@pytest.mark.parametrize("data, match", [
    (b"\x00\x01\x00\x00" + b"\x00" * 8 + b"\x06\x00\x00\x00" + b"world" + b"X"
     + b"\x00" * 6, r"not NUL-terminated"),
    (b"\x00\x01\x00\x00" + b"\x00" * 8 + b"\x06\x00\x00\x00" + b"wo\x00ld\x00"
     + b"\x00" * 6, r"NUL character inside"),
    (b"\x00\x01\x00\x00" + b"\x00" * 8 + b"\x03\x00\x00\x00" + b"\xff\xfe\x00"
     + b"\x00" + b"\x00" * 4, r"not valid UTF-8"),
    (b"\x00\x01\x00\x00" + b"\x00" * 8 + b"\x01\x00\x00\x00\x00" + b"\x00" * 3
     + b"\xff\xff\xff\x0f", r"truncated: 268435455 poses"),
    ("not bytes", r"expected bytes"),
])
def test_malformed_pose_arrays(data, match):
    with pytest.raises(MsgError, match=match):
        mt.decode_pose_array(data)


def test_decoded_non_finite_or_zero_quaternion_raises():
    good = serialize_message(pose_array_msg([(1.0, 2.0)], [(0.0, 1.0)], 0, "w"))
    nan = serialize_message(pose_array_msg([(math.nan, 2.0)], [(0.0, 1.0)], 0, "w"))
    zero = serialize_message(pose_array_msg([(1.0, 2.0)], [(0.0, 0.0)], 0, "w"))
    assert mt.decode_pose_array(good).headings.tolist() == [[1.0, 0.0]]
    with pytest.raises(MsgError, match=r"pose 0 has a non-finite value"):
        mt.decode_pose_array(nan)
    with pytest.raises(MsgError, match=r"pose 0 has orientation \(z, w\) = \(0.0, 0.0\)"):
        mt.decode_pose_array(zero)


@pytest.mark.parametrize("n", [0, 1, 5, 1000])
@pytest.mark.parametrize("frame_id", ["", "w", "world", "abcdefgh", "\U0010ffff"])
def test_pose_array_layout_is_what_the_encoder_writes(n, frame_id):
    rng = np.random.default_rng(n)
    a = rng.random(n) * 6
    data = mt.encode_pose_array(rng.random((n, 2)), np.stack([np.cos(a), np.sin(a)], 1),
                                       -3 * 10**9 + 7, frame_id)
    layout = mt.pose_array_layout(n, frame_id)
    assert layout.matches(data) and layout.size == len(data)
    assert not mt.pose_array_layout(n + 1, frame_id).matches(data)
    assert not mt.pose_array_layout(n, frame_id + "x").matches(data)
    assert not layout.matches(data + b"\x00")
    with pytest.raises(MsgError, match="not encodable as UTF-8"):
        mt.pose_array_layout(n, "\ud800")
    assert mt.pose_array_layout(2**32 - 1, frame_id).size > 2**35   # nothing allocated


def test_pose_array_mean_heading_of_one_pose_is_its_decoded_heading_bit_for_bit():
    """Single-pose frames expose each term's rounding (in a long sum a last-bit difference of
    a term is mostly absorbed): the compiled loop computes every heading as the decoder does."""
    rng = np.random.default_rng(21)
    for theta, scale in zip(rng.uniform(-np.pi, np.pi, 3000), rng.uniform(0.5, 2.0, 3000)):
        heads = np.array([[np.cos(theta), np.sin(theta)]]) * scale
        data = mt.encode_pose_array(np.zeros((1, 2)), heads, 1, "map")
        assert (mt.pose_array_mean_heading(data)[2].tobytes()
                == mt.decode_pose_array(data).headings[0].tobytes())


@pytest.mark.parametrize("n", [1, 3, 1000, 40001])
def test_pose_array_mean_heading_is_the_decoded_mean_bit_for_bit(n):
    """The analyzer's path (mean heading straight from the bytes) equals decoding the frame and
    averaging its headings, to the last bit (the live outputs equal the bag's analysis), and it
    refuses what the decoder refuses, with the same message."""
    rng = np.random.default_rng(n)
    theta = rng.uniform(-np.pi, np.pi, n) * (0.05 if n > 1000 else 1.0)   # (a polar flock too)
    heads = np.stack([np.cos(theta), np.sin(theta)], axis=1) * rng.uniform(0.5, 2.0, (n, 1))
    data = mt.encode_pose_array(rng.uniform(0, 50, (n, 2)), heads, 7_000_000_123, "map")
    stamp, count, mean = mt.pose_array_mean_heading(data)
    assert (stamp, count) == (7_000_000_123, n)
    assert mean.tobytes() == mt.decode_pose_array(data).headings.mean(axis=0).tobytes()
    poses_at = len(data) - 56 * n
    for k, value in ((0, np.nan), (6, np.inf)):          # position x; orientation w
        bad = bytearray(data)
        at = poses_at + 56 * (n - 1) + 8 * k
        bad[at:at + 8] = np.float64(value).tobytes()
        with pytest.raises(MsgError) as want:
            mt.decode_pose_array(bytes(bad))
        with pytest.raises(MsgError, match=f"pose {n - 1} has a non-finite value") as got:
            mt.pose_array_mean_heading(bytes(bad))
        assert str(got.value) == str(want.value)
    for k in {0, n - 1}:                                    # pose k: z = w = 0
        zero = bytearray(data)
        zero[poses_at + 56 * k + 40:poses_at + 56 * k + 56] = bytes(16)
        with pytest.raises(MsgError) as want:
            mt.decode_pose_array(bytes(zero))
        with pytest.raises(MsgError, match=f"pose {k} has orientation") as got:
            mt.pose_array_mean_heading(bytes(zero))
        assert str(got.value) == str(want.value)
    with pytest.raises(MsgError, match="truncated"):
        mt.pose_array_mean_heading(data[:-8])
