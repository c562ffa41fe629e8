"""Pure-numpy CDR codecs for the standard messages the project publishes and records.

Wire format: XCDR1 little-endian (``PLAIN_CDR``), as ``rclpy.serialization.serialize_message``
writes it on Jazzy: a 4-byte encapsulation header ``00 01 00 00``, then the fields, each aligned
to its own size *relative to the byte after the header*:

- ``string``: ``uint32`` length including the NUL, the UTF-8 bytes, the NUL (no padding after);
- ``sequence<T>``: ``uint32`` element count (aligned 4), then the elements;
- ``float64`` / ``int64``: aligned 8; ``int32`` / ``uint32``: aligned 4.

Two details that make the bytes equal to rclpy's (``tests/test_msg_tools.py`` checks them):

- a ``float64[]`` (Float64MultiArray.data) is aligned to 8 even when it is empty, so an empty
  Float64MultiArray is 20 bytes, not 16 (Fast-CDR aligns before it looks at the count), while an
  empty ``Pose[]`` gets no alignment after its count;
- padding bytes are written as zeros here. rclpy leaves them *uninitialised* (whatever was in
  the buffer), so its output can differ from ours, and from itself, in padding bytes only.

Decoders take ``bytes``, ``bytearray`` or ``memoryview``. Arrays copied straight from the
message (PoseFrame.positions, Float64MultiArray data, StampedVector.xyz) are zero-copy views into
that buffer: read-only for ``bytes``, and they change if a bytearray is reused; copy them to
keep or modify. Every malformed input raises :class:`msg_tools.MsgError` naming the value and
the valid range.

The quaternion of a heading is computed by :func:`yaw_quaternion` with exactly rounded
arithmetic only (no trigonometry), so encoded bytes are identical on every machine.
"""

from __future__ import annotations

import math
import struct
import threading
from functools import lru_cache
from types import MappingProxyType
from typing import Callable, Mapping, NamedTuple

import numpy as np

from . import definitions as _defs
from .errors import MsgError, checked_integer

__all__ = [
    "CDR_HEADER",
    "PoseFrame",
    "StampedVector",
    "Codec",
    "CODECS",
    "split_stamp",
    "encode_pose_array",
    "encode_pose_array_yaw",
    "yaw_quaternion",
    "decode_pose_array",
    "PoseArrayLayout",
    "pose_array_layout",
    "encode_string",
    "decode_string",
    "encode_float64",
    "decode_float64",
    "encode_int64",
    "decode_int64",
    "encode_float64_multi_array",
    "decode_float64_multi_array",
    "encode_clock",
    "decode_clock",
    "encode_vector3_stamped",
    "decode_vector3_stamped",
    "encode_point_stamped",
    "decode_point_stamped",
]

#: Encapsulation header of little-endian plain CDR (representation id 0x0001, options 0).
CDR_HEADER = b"\x00\x01\x00\x00"

_NS_PER_S = 1_000_000_000
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1
_INT64_MIN, _INT64_MAX = -(2**63), 2**63 - 1
#: Range of stamp_ns whose seconds fit in builtin_interfaces/Time.sec (int32).
STAMP_NS_MIN = _INT32_MIN * _NS_PER_S
STAMP_NS_MAX = _INT32_MAX * _NS_PER_S + _NS_PER_S - 1
_POSE_DOUBLES = 7  # Point(x, y, z) + Quaternion(x, y, z, w)
_MAX_TRAILING_PADDING = 7

_S_TIME = struct.Struct("<iI")
_S_U32 = struct.Struct("<I")
_S_F64 = struct.Struct("<d")
_S_I64 = struct.Struct("<q")
_S_3F64 = struct.Struct("<3d")
_PAD = b"\x00" * 8


class PoseFrame(NamedTuple):
    """A decoded geometry_msgs/PoseArray of a planar flock.

    positions: (N, 2) float64, Point (x, y) (z is ignored), a read-only view into the message.
    headings: (N, 2) float64 unit vectors (cos θ, sin θ) of the yaw quaternion.
    yaw: (N,) float64 θ = atan2(hy, hx) in (−π, π].
    """

    stamp_ns: int
    frame_id: str
    positions: np.ndarray
    headings: np.ndarray
    yaw: np.ndarray


class StampedVector(NamedTuple):
    """A decoded geometry_msgs/Vector3Stamped or PointStamped: ``xyz`` is (3,) float64."""

    stamp_ns: int
    frame_id: str
    xyz: np.ndarray


class Codec(NamedTuple):
    """Encoder and decoder of one message type (see :data:`CODECS`)."""

    msgtype: str
    encode: Callable[..., bytes]
    decode: Callable[[bytes | memoryview], object]


# --------------------------------------------------------------------------------------------
# shared helpers


def _align(offset: int, size: int) -> int:
    return (offset + size - 1) & -size


def split_stamp(stamp_ns: int) -> tuple[int, int]:
    """``(sec, nanosec)`` of a builtin_interfaces/Time for ``stamp_ns`` integer nanoseconds.

    sec = stamp_ns // 10**9 must fit int32, i.e. STAMP_NS_MIN <= stamp_ns <= STAMP_NS_MAX;
    nanosec = stamp_ns % 10**9 (so a negative stamp has a positive nanosec, as in rclpy's Time).
    """
    stamp = checked_integer(stamp_ns, "stamp_ns", MsgError, "an integer number of nanoseconds")
    sec, nanosec = divmod(stamp, _NS_PER_S)
    if not _INT32_MIN <= sec <= _INT32_MAX:
        raise MsgError(
            f"stamp_ns={stamp} gives sec={sec}, outside the int32 range of "
            f"builtin_interfaces/Time.sec; valid stamp_ns is [{STAMP_NS_MIN}, {STAMP_NS_MAX}]")
    return sec, nanosec


@lru_cache(maxsize=256)
def _string_block(text: str, what: str) -> bytes:
    """CDR string: uint32 length incl. NUL, UTF-8 bytes, NUL (cached: frame ids repeat)."""
    if "\x00" in text:
        raise MsgError(f"{what} must not contain a NUL character, got {text!r}")
    try:
        raw = text.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise MsgError(f"{what} is not encodable as UTF-8: {text!r} ({exc})") from None
    return _S_U32.pack(len(raw) + 1) + raw + b"\x00"


def _string(text: object, what: str) -> bytes:
    if not isinstance(text, str):
        raise MsgError(f"{what} must be a str, got {type(text).__name__} {text!r}")
    return _string_block(text, what)


def _header(stamp_ns: int, frame_id: str) -> bytes:
    """CDR of std_msgs/Header (without the encapsulation header); its length is the offset of
    the next field relative to the start of the data."""
    sec, nanosec = split_stamp(stamp_ns)
    return _S_TIME.pack(sec, nanosec) + _string(frame_id, "frame_id")


def _float_array(value: object, what: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MsgError(f"{what} must be an array of real numbers ({exc})") from None
    return arr


def _check_finite(arr: np.ndarray, what: str) -> None:
    # fast path: a finite sum proves every element finite (NaN and inf propagate)
    if math.isfinite(arr.sum()):
        return
    finite = np.isfinite(arr)
    if not finite.all():
        bad = int(np.flatnonzero(~finite.reshape(len(arr), -1).all(axis=1))[0])
        raise MsgError(f"{what} must be finite; row {bad} is {arr[bad].tolist()}")


def _points_2d(value: object, what: str, n: int | None = None) -> np.ndarray:
    arr = _float_array(value, what)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise MsgError(f"{what} must have shape (N, 2), got {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise MsgError(f"{what} must have shape ({n}, 2) to match positions, got {arr.shape}")
    _check_finite(arr, what)
    return arr


class _Cursor:
    """Bounds-checked reader over one CDR message (offsets relative to the data start)."""

    __slots__ = ("buf", "size", "pos", "what")

    def __init__(self, data: bytes | bytearray | memoryview, what: str):
        try:
            view = memoryview(data)
        except TypeError:
            raise MsgError(
                f"{what}: expected bytes, bytearray or memoryview, got {type(data).__name__}"
            ) from None
        if view.ndim != 1 or view.itemsize != 1:
            try:
                view = view.cast("B")
            except TypeError as exc:
                raise MsgError(f"{what}: buffer must be C-contiguous bytes ({exc})") from None
        if len(view) < 4:
            raise MsgError(f"{what}: truncated: {len(view)} bytes, shorter than the 4-byte CDR "
                           f"encapsulation header")
        if view[0] != 0 or view[1] != 1:
            raise MsgError(
                f"{what}: encapsulation header {bytes(view[:4]).hex(' ')} is not little-endian "
                f"plain CDR (00 01 xx xx)")
        self.buf = view
        self.size = len(view) - 4
        self.pos = 0
        self.what = what

    def need(self, nbytes: int, field: str) -> None:
        if self.pos + nbytes > self.size:
            raise MsgError(
                f"{self.what}: truncated: {field} needs bytes {self.pos}..{self.pos + nbytes} "
                f"of the data, but it has only {self.size} (after the 4-byte header)")

    def align(self, size: int) -> None:
        self.pos = _align(self.pos, size)

    def u32(self, field: str) -> int:
        self.align(4)
        self.need(4, field)
        (value,) = _S_U32.unpack_from(self.buf, 4 + self.pos)
        self.pos += 4
        return value

    def time_ns(self, field: str) -> int:
        self.align(4)
        self.need(8, field)
        sec, nanosec = _S_TIME.unpack_from(self.buf, 4 + self.pos)
        self.pos += 8
        return sec * _NS_PER_S + nanosec

    def f64(self, field: str) -> float:
        self.align(8)
        self.need(8, field)
        (value,) = _S_F64.unpack_from(self.buf, 4 + self.pos)
        self.pos += 8
        return value

    def i64(self, field: str) -> int:
        self.align(8)
        self.need(8, field)
        (value,) = _S_I64.unpack_from(self.buf, 4 + self.pos)
        self.pos += 8
        return value

    def string(self, field: str) -> str:
        length = self.u32(f"{field} length")
        if length == 0:
            raise MsgError(f"{self.what}: {field} has length 0; a CDR string holds at least its "
                           f"NUL terminator")
        self.need(length, field)
        start = 4 + self.pos
        raw = bytes(self.buf[start:start + length])
        self.pos += length
        if raw[-1] != 0:
            raise MsgError(f"{self.what}: {field} is not NUL-terminated")
        raw = raw[:-1]
        if b"\x00" in raw:
            raise MsgError(f"{self.what}: {field} contains a NUL character inside the string")
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise MsgError(f"{self.what}: {field} is not valid UTF-8 ({exc})") from None

    def f64_array(self, count: int, field: str) -> np.ndarray:
        self.need(8 * count, field)
        arr = np.frombuffer(self.buf, dtype="<f8", count=count, offset=4 + self.pos)
        self.pos += 8 * count
        return arr

    def finish(self) -> None:
        trailing = self.size - self.pos
        if trailing > _MAX_TRAILING_PADDING:
            raise MsgError(
                f"{self.what}: {trailing} unexpected bytes after the end of the message "
                f"(data is {self.size} bytes, message ends at {self.pos}; at most "
                f"{_MAX_TRAILING_PADDING} bytes of padding are allowed)")


# --------------------------------------------------------------------------------------------
# geometry_msgs/PoseArray


def _pose_rows(n: int) -> np.ndarray:
    """(7, N) little-endian buffer: one row per Pose field (x, y, z, qx, qy, qz, qw)."""
    return np.empty((_POSE_DOUBLES, n), dtype="<f8")


def _pose_array_prefix(n: int, stamp_ns: int, frame_id: str) -> bytes:
    """The bytes of a PoseArray of ``n`` poses before its first pose."""
    header = _header(stamp_ns, frame_id)
    count_at = _align(len(header), 4)
    poses_at = _align(count_at + 4, 8) if n else count_at + 4
    return b"".join((CDR_HEADER, header, _PAD[: count_at - len(header)], _S_U32.pack(n),
                     _PAD[: poses_at - count_at - 4]))


def _pose_array_bytes(positions: np.ndarray, rows: np.ndarray, stamp_ns: int,
                      frame_id: str) -> bytes:
    """Assemble the message from ``rows`` (see _pose_rows) whose rows 5, 6 hold z, w."""
    n = positions.shape[0]
    rows[0:2] = positions.T
    rows[2:5] = 0.0
    # filling (7, N) rows and transposing once in tobytes is ~2x faster than filling (N, 7)
    return _pose_array_prefix(n, stamp_ns, frame_id) + rows.T.tobytes()


_SCRATCH = threading.local()


def _scratch(size: int) -> bytearray:
    """This thread's buffer of ``size`` bytes, kept from one message to the next: a fresh
    megabyte-sized buffer costs its page faults on every frame (at N = 10⁵ the encoding took
    3× as long), and the message is copied out of it into its bytes anyway."""
    buf = getattr(_SCRATCH, "buf", None)
    if buf is None or len(buf) != size:
        buf = _SCRATCH.buf = bytearray(size)
    return buf


@lru_cache(maxsize=None)
def _kernels():
    """The compiled loops (:mod:`msg_tools._pose_kernels`), imported on first use: numba is
    loaded only by a process that encodes poses."""
    from . import _pose_kernels
    return _pose_kernels


def yaw_quaternion(headings: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(z, w) = (sin(θ/2), cos(θ/2))``, θ = atan2(hy, hx), of (N, 2) finite non-zero headings.

    Computed without trigonometric functions, from the half-angle identity
    (cos(θ/2), sin(θ/2)) ∝ (r + hx, hy), r = |h|, which for hx < 0 is used in the equivalent
    form (|hy|, sign(hy)(r − hx)) so that nothing cancels near θ = ±π. Only +, −, ×, ÷, sqrt
    and sign copies are used, which IEEE 754 rounds exactly, so the bits are the same on every
    machine and in pure Python (numpy's SIMD arctan2/sin/cos differ from libm in the last bit
    for some inputs); they agree with sin/cos(atan2(hy, hx)/2) to a few ulp. θ = ±π
    (hy = ±0, hx < 0) gives w = 0, z = ±1 exactly. MsgError for a heading whose squared norm
    is not in (0, inf).
    """
    head = _float_array(headings, "headings")
    if head.ndim != 2 or head.shape[1] != 2:
        raise MsgError(f"headings must have shape (N, 2), got {head.shape}")
    with np.errstate(over="ignore"):
        r2 = head[:, 0] * head[:, 0] + head[:, 1] * head[:, 1]
    ok = (r2 > 0.0) & (r2 < np.inf)            # NaN fails both
    if not ok.all():
        bad = int(np.flatnonzero(~ok)[0])
        raise MsgError(f"headings must be finite and non-zero; row {bad} is "
                       f"{head[bad].tolist()}")
    z = np.empty(head.shape[0])
    w = np.empty(head.shape[0])
    _kernels().quaternions(head, z, w)
    return z, w


def encode_pose_array(positions: np.ndarray, headings: np.ndarray, stamp_ns: int,
                      frame_id: str) -> bytes:
    """CDR of a geometry_msgs/PoseArray of a planar flock.

    positions: (N, 2) float64 -> Point(x, y, 0).
    headings: (N, 2) direction vectors (unit by convention; only the direction is used)
        -> yaw quaternion (0, 0, sin(θ/2), cos(θ/2)), θ = atan2(hy, hx) (see yaw_quaternion).
    stamp_ns: integer sim time in ns -> header.stamp (sec = stamp_ns // 10**9 as int32,
        nanosec = stamp_ns % 10**9).
    frame_id: header.frame_id (UTF-8, no NUL).

    Raises MsgError on a wrong shape, a non-finite value, a zero heading, a bad stamp or frame_id.
    """
    pos = _points_2d(positions, "positions")
    head = _points_2d(headings, "headings", pos.shape[0])
    n = pos.shape[0]
    prefix = _pose_array_prefix(n, stamp_ns, frame_id)
    buf = _scratch(len(prefix) + 8 * _POSE_DOUBLES * n)
    buf[:len(prefix)] = prefix
    out = np.frombuffer(buf, dtype="<f8", offset=len(prefix)).reshape(n, _POSE_DOUBLES)
    bad = _kernels().pose_rows(pos, head, out) if n else -1
    if bad >= 0:       # |h| > 1e154 overflows to inf: rejected too
        hx, hy = (float(v) for v in head[bad])
        raise MsgError(f"headings must be non-zero unit vectors; row {bad} is {[hx, hy]} "
                       f"(squared norm {hx * hx + hy * hy})")
    return bytes(buf)


def encode_pose_array_yaw(positions: np.ndarray, yaw: np.ndarray, stamp_ns: int,
                          frame_id: str) -> bytes:
    """As :func:`encode_pose_array` with the yaw angles θ (N,) in radians given directly:
    quaternion (0, 0, sin(θ/2), cos(θ/2)) by numpy's sin and cos; any finite real θ."""
    pos = _points_2d(positions, "positions")
    theta = _float_array(yaw, "yaw")
    if theta.shape != (pos.shape[0],):
        raise MsgError(f"yaw must have shape ({pos.shape[0]},) to match positions, "
                       f"got {theta.shape}")
    if not np.isfinite(theta).all():
        bad = int(np.flatnonzero(~np.isfinite(theta))[0])
        raise MsgError(f"yaw must be finite; element {bad} is {theta[bad]}")
    half = 0.5 * theta
    rows = _pose_rows(pos.shape[0])
    np.sin(half, out=rows[5])
    np.cos(half, out=rows[6])
    return _pose_array_bytes(pos, rows, stamp_ns, frame_id)


class PoseArrayLayout(NamedTuple):
    """The bytes every PoseArray of ``n`` poses in frame ``frame_id`` shares (see
    :func:`pose_array_layout`): ``data[STAMP_END:STAMP_END + len(prefix)] == prefix`` and
    ``len(data) == size``; only the stamp and the poses differ between such messages."""

    prefix: bytes
    size: int

    def matches(self, data: bytes | bytearray | memoryview) -> bool:
        """Whether ``data`` is laid out as a PoseArray of these ``n`` poses and frame_id (a
        length and one short comparison: cheap enough for every frame)."""
        return len(data) == self.size and data[12:12 + len(self.prefix)] == self.prefix


def pose_array_layout(n: int, frame_id: str) -> PoseArrayLayout:
    """The layout of the CDR of a PoseArray of ``n`` poses with header.frame_id ``frame_id`` as
    :func:`encode_pose_array` writes it: the bytes after the 8-byte stamp up to the first pose
    (frame_id, padding, pose count, padding) and the message's length. No pose is allocated
    (``n`` may be any count up to 2**32 - 1). MsgError for a bad ``n`` or frame_id."""
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) \
            or not 0 <= n <= 0xFFFFFFFF:
        raise MsgError(f"pose count must be an integer in [0, {0xFFFFFFFF}], got {n!r}")
    head = _string(frame_id, "frame_id")
    header_len = 8 + len(head)
    count_at = _align(header_len, 4)
    poses_at = _align(count_at + 4, 8) if n else count_at + 4
    prefix = head + _PAD[: count_at - header_len] + _S_U32.pack(int(n)) \
        + _PAD[: poses_at - count_at - 4]
    return PoseArrayLayout(prefix, 4 + poses_at + 8 * _POSE_DOUBLES * int(n))


def _checked_poses(data: bytes | bytearray | memoryview) -> tuple[int, str, np.ndarray]:
    """(stamp_ns, frame_id, the (n, 7) poses as a read-only view into ``data``) of the CDR of
    a PoseArray, every value checked finite (MsgError otherwise, or for malformed bytes)."""
    cur = _Cursor(data, "PoseArray")
    stamp_ns = cur.time_ns("header.stamp")
    frame_id = cur.string("header.frame_id")
    n = cur.u32("poses length")
    if n:
        cur.align(8)
    poses = cur.f64_array(n * _POSE_DOUBLES, f"{n} poses").reshape(n, _POSE_DOUBLES)
    cur.finish()
    if not math.isfinite(poses.sum()):  # a finite sum proves every value finite
        finite = np.isfinite(poses).all(axis=1)
        if not finite.all():
            bad = int(np.flatnonzero(~finite)[0])
            raise MsgError(f"PoseArray: pose {bad} has a non-finite value: {poses[bad].tolist()}")
    return stamp_ns, frame_id, poses


def _no_yaw(poses: np.ndarray, bad: int) -> MsgError:
    z, w = poses[bad, 5], poses[bad, 6]
    return MsgError(f"PoseArray: pose {bad} has orientation (z, w) = ({z}, {w}), whose squared "
                    f"norm {w * w + z * z} is not in (0, inf), so no yaw")


def _heading_components(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(cos θ, sin θ) = (w² − z², 2wz) / (w² + z²) of checked poses; MsgError for z = w = 0."""
    z, w = poses[:, 5], poses[:, 6]
    ww = w * w
    zz = z * z
    norm = ww + zz
    if poses.shape[0] and not (norm.min() > 0.0 and norm.max() < np.inf):
        raise _no_yaw(poses, int(np.flatnonzero(~((norm > 0.0) & (norm < np.inf)))[0]))
    hx = ww - zz
    hx /= norm
    hy = w * z
    hy *= 2.0
    hy /= norm
    return hx, hy


def decode_pose_array(data: bytes | bytearray | memoryview) -> PoseFrame:
    """Decode the CDR of a geometry_msgs/PoseArray into a :class:`PoseFrame`.

    headings = (w² − z², 2wz) / (w² + z²) = (cos θ, sin θ) for the yaw-only quaternion
    (0, 0, sin(θ/2), cos(θ/2)); the x, y quaternion components and Point.z are ignored.
    Raises MsgError on truncated or malformed bytes, a non-finite value or a quaternion with
    z = w = 0. positions is a read-only view into ``data``; headings and yaw are new arrays.
    """
    stamp_ns, frame_id, poses = _checked_poses(data)
    hx, hy = _heading_components(poses)
    headings = np.empty((poses.shape[0], 2), dtype=np.float64)
    headings[:, 0] = hx
    headings[:, 1] = hy
    yaw = np.arctan2(hy, hx)
    return PoseFrame(stamp_ns, frame_id, poses[:, 0:2], headings, yaw)


def pose_array_mean_heading(data: bytes | bytearray | memoryview) -> tuple[int, int, np.ndarray]:
    """(stamp_ns, n, mean heading) of the CDR of a geometry_msgs/PoseArray, without building
    the frame: the live analyzer's path, which needs only Φ̄ = (1/N) Σ h_i.

    Checks what :func:`decode_pose_array` checks (the same MsgError for truncated or malformed
    bytes, a non-finite value, a quaternion with z = w = 0) and returns the same mean, bit for
    bit, as ``decode_pose_array(data).headings.mean(axis=0)``: the same heading components,
    summed in the same (sequential) order, divided by n (NaN for n = 0). No yaw, no positions
    and no (n, 2) array."""
    stamp_ns, _, poses = _checked_poses(data)
    n = poses.shape[0]
    if n == 0:
        return stamp_ns, 0, np.full(2, np.nan)
    # numpy reduces an (n, 2) array over axis 0 row after row: a running sum, which is what
    # the compiled loop computes, term by term as _heading_components (mean = that sum / n)
    bad, sx, sy = _kernels().heading_sums(poses)
    if bad >= 0:
        raise _no_yaw(poses, bad)
    mean = np.array([sx, sy])
    mean /= n
    return stamp_ns, n, mean


def encode_string(text: str) -> bytes:
    """CDR of std_msgs/String (UTF-8, no NUL)."""
    return CDR_HEADER + _string(text, "String.data")


def decode_string(data: bytes | bytearray | memoryview) -> str:
    cur = _Cursor(data, "String")
    text = cur.string("data")
    cur.finish()
    return text


def _real(value: object, what: str) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer,
                                                                     np.floating)):
        raise MsgError(f"{what} must be a real number, got {type(value).__name__} {value!r}")
    return float(value)


def encode_float64(value: float) -> bytes:
    """CDR of std_msgs/Float64 (NaN and ±inf are carried as they are)."""
    return CDR_HEADER + _S_F64.pack(_real(value, "Float64.data"))


def decode_float64(data: bytes | bytearray | memoryview) -> float:
    cur = _Cursor(data, "Float64")
    value = cur.f64("data")
    cur.finish()
    return value


def encode_int64(value: int) -> bytes:
    """CDR of std_msgs/Int64; value must be an integer in [−2**63, 2**63 − 1]."""
    number = checked_integer(value, "Int64.data", MsgError)
    if not _INT64_MIN <= number <= _INT64_MAX:
        raise MsgError(f"Int64.data={number} is outside [{_INT64_MIN}, {_INT64_MAX}]")
    return CDR_HEADER + _S_I64.pack(number)


def decode_int64(data: bytes | bytearray | memoryview) -> int:
    cur = _Cursor(data, "Int64")
    value = cur.i64("data")
    cur.finish()
    return value


def encode_float64_multi_array(values: np.ndarray) -> bytes:
    """CDR of std_msgs/Float64MultiArray with an empty layout (no dims, data_offset 0).

    values: 1-D array of float64 (NaN and ±inf allowed)."""
    arr = _float_array(values, "Float64MultiArray.data")
    if arr.ndim != 1:
        raise MsgError(f"Float64MultiArray.data must be 1-D, got shape {arr.shape}; "
                       f"flatten it (the empty layout carries no shape)")
    # dim count 0 @0, data_offset 0 @4, data count @8, pad to 16 (Fast-CDR pads even if empty)
    return b"".join((CDR_HEADER, b"\x00" * 8, _S_U32.pack(arr.size), b"\x00" * 4,
                     arr.astype("<f8", copy=False).tobytes()))


def decode_float64_multi_array(data: bytes | bytearray | memoryview) -> np.ndarray:
    """Decode std_msgs/Float64MultiArray: its ``data`` as a read-only (n,) float64 view.

    A non-empty layout is parsed (so the bytes are validated) and dropped."""
    cur = _Cursor(data, "Float64MultiArray")
    ndim = cur.u32("layout.dim length")
    for i in range(ndim):
        cur.string(f"layout.dim[{i}].label")
        cur.u32(f"layout.dim[{i}].size")
        cur.u32(f"layout.dim[{i}].stride")
    cur.u32("layout.data_offset")
    n = cur.u32("data length")
    if n:  # empty data: the 4 padding bytes Fast-CDR adds may be there or not (finish allows)
        cur.align(8)
    values = cur.f64_array(n, f"{n} data values")
    cur.finish()
    return values


# --------------------------------------------------------------------------------------------
# rosgraph_msgs/Clock, geometry_msgs/Vector3Stamped, geometry_msgs/PointStamped


def encode_clock(stamp_ns: int) -> bytes:
    """CDR of rosgraph_msgs/Clock for sim time ``stamp_ns``."""
    return CDR_HEADER + _S_TIME.pack(*split_stamp(stamp_ns))


def decode_clock(data: bytes | bytearray | memoryview) -> int:
    """Decode rosgraph_msgs/Clock to integer nanoseconds."""
    cur = _Cursor(data, "Clock")
    stamp_ns = cur.time_ns("clock")
    cur.finish()
    return stamp_ns


def _xyz(value: object, what: str) -> tuple[float, float, float]:
    arr = _float_array(value, what)
    if arr.shape not in ((2,), (3,)):
        raise MsgError(f"{what} must have shape (3,) or (2,) (z = 0), got {arr.shape}")
    if arr.shape == (2,):
        return float(arr[0]), float(arr[1]), 0.0
    return float(arr[0]), float(arr[1]), float(arr[2])


def _encode_stamped3(value: object, stamp_ns: int, frame_id: str, what: str) -> bytes:
    header = _header(stamp_ns, frame_id)
    at = _align(len(header), 8)
    return b"".join((CDR_HEADER, header, _PAD[: at - len(header)],
                     _S_3F64.pack(*_xyz(value, what))))


def _decode_stamped3(data: bytes | bytearray | memoryview, what: str) -> StampedVector:
    cur = _Cursor(data, what)
    stamp_ns = cur.time_ns("header.stamp")
    frame_id = cur.string("header.frame_id")
    cur.align(8)
    xyz = cur.f64_array(3, "x, y, z")
    cur.finish()
    return StampedVector(stamp_ns, frame_id, xyz)


def encode_vector3_stamped(vector: np.ndarray, stamp_ns: int, frame_id: str) -> bytes:
    """CDR of geometry_msgs/Vector3Stamped; vector is (3,) or (2,) (then z = 0)."""
    return _encode_stamped3(vector, stamp_ns, frame_id, "Vector3Stamped.vector")


def decode_vector3_stamped(data: bytes | bytearray | memoryview) -> StampedVector:
    return _decode_stamped3(data, "Vector3Stamped")


def encode_point_stamped(point: np.ndarray, stamp_ns: int, frame_id: str) -> bytes:
    """CDR of geometry_msgs/PointStamped; point is (3,) or (2,) (then z = 0)."""
    return _encode_stamped3(point, stamp_ns, frame_id, "PointStamped.point")


def decode_point_stamped(data: bytes | bytearray | memoryview) -> StampedVector:
    return _decode_stamped3(data, "PointStamped")


#: msgtype -> Codec, for every type in :data:`msg_tools.MSG_DEFINITIONS`.
CODECS: Mapping[str, Codec] = MappingProxyType({
    _defs.POSE_ARRAY: Codec(_defs.POSE_ARRAY, encode_pose_array, decode_pose_array),
    _defs.STRING: Codec(_defs.STRING, encode_string, decode_string),
    _defs.FLOAT64: Codec(_defs.FLOAT64, encode_float64, decode_float64),
    _defs.INT64: Codec(_defs.INT64, encode_int64, decode_int64),
    _defs.FLOAT64_MULTI_ARRAY: Codec(_defs.FLOAT64_MULTI_ARRAY, encode_float64_multi_array,
                                     decode_float64_multi_array),
    _defs.CLOCK: Codec(_defs.CLOCK, encode_clock, decode_clock),
    _defs.VECTOR3_STAMPED: Codec(_defs.VECTOR3_STAMPED, encode_vector3_stamped,
                                 decode_vector3_stamped),
    _defs.POINT_STAMPED: Codec(_defs.POINT_STAMPED, encode_point_stamped, decode_point_stamped),
})

