"""A flock frame as Foxglove scene messages (``foxglove.messages``, PyPI ``foxglove-sdk``).

Pure conversion, no ROS and no server: arrays in, Foxglove messages out (the server node,
:mod:`..nodes.foxglove_server`, logs them). Units are the model's (lengths in R, the interaction
radius; angles in rad).

* :func:`scene_update`: one ``foxglove.SceneUpdate`` (encoded) with the entity ``flock`` (one arrow per
  shown particle at (x, y, 0) along its heading θ_i, coloured by θ_i with the same cyclic map as
  the movies, ``render.heading_cmap``), the entity ``leaders`` (a sphere in the movies' leader
  green, ``render.LEADER_RGB``, under each leader) and, in a periodic box, the entity ``box``
  (its outline).
* :func:`centre_transform`: the ``foxglove.FrameTransforms`` that places the frame
  ``flock_centre`` at the flock's centre of mass (open space) or the box centre (periodic), for a
  3D panel that follows the flock.

The arrows are encoded with numpy (:func:`arrows_field`, the bytes ``foxglove.messages`` would
write, every field present): about 0.1 µs per arrow. :func:`shown_indices` caps them at
``max_arrows`` all the same (every k-th particle, leaders always): a browser draws a few thousand
arrows 20 times a second, not a million.
"""
from __future__ import annotations

import functools
import math

import numpy as np

__all__ = ["SCENE", "SCENE_TF", "FLOCK_CENTRE", "shown_indices", "heading_rgba", "arrows_field",
           "scene_update", "centre_transform"]

#: the Foxglove channels of the scene and of its transform (relative to the flock's namespace)
SCENE = "flock/scene"
SCENE_TF = "flock/scene_tf"
#: the frame :func:`centre_transform` publishes (child of the flock's frame_id)
FLOCK_CENTRE = "flock_centre"


def shown_indices(n: int, leaders, max_arrows: int) -> np.ndarray:
    """The particles drawn as arrows: all when ``n <= max_arrows``, else every k-th
    (k = ceil(n / max_arrows)) plus every leader; sorted, unique."""
    if max_arrows < 1:
        raise ValueError(f"max_arrows = {max_arrows!r} must be an integer >= 1")
    if n <= max_arrows:
        return np.arange(n)
    k = math.ceil(n / max_arrows)
    lead = np.asarray([i for i in leaders if 0 <= i < n], np.int64)
    return np.union1d(np.arange(0, n, k), lead)


@functools.lru_cache(maxsize=1)
def _heading_cmap():
    from .render import heading_cmap

    return heading_cmap()


def heading_rgba(yaw: np.ndarray) -> np.ndarray:
    """(N, 4) RGBA in [0, 1] of the headings θ ∈ (−π, π] (``render.heading_cmap``)."""
    return _heading_cmap()((np.asarray(yaw, np.float64) + math.pi) / (2 * math.pi))


#: one ``ArrowPrimitive`` as the repeated field 7 (``arrows``) of a ``SceneEntity``, protobuf
#: with every field present (fixed size): pose {position {x, y, z}, orientation {x, y, z, w}},
#: shaft_length, shaft_diameter, head_length, head_diameter, color {r, g, b, a}
_D = "<f8"
_ARROW = np.dtype([
    ("key", "u1"), ("len", "u1", 2),
    ("pose_key", "u1"), ("pose_len", "u1"),
    ("pos_key", "u1"), ("pos_len", "u1"),
    ("kx", "u1"), ("x", _D), ("ky", "u1"), ("y", _D), ("kz", "u1"), ("z", _D),
    ("ori_key", "u1"), ("ori_len", "u1"),
    ("kqx", "u1"), ("qx", _D), ("kqy", "u1"), ("qy", _D), ("kqz", "u1"), ("qz", _D),
    ("kqw", "u1"), ("qw", _D),
    ("k2", "u1"), ("shaft_length", _D), ("k3", "u1"), ("shaft_diameter", _D),
    ("k4", "u1"), ("head_length", _D), ("k5", "u1"), ("head_diameter", _D),
    ("col_key", "u1"), ("col_len", "u1"),
    ("kr", "u1"), ("r", _D), ("kg", "u1"), ("g", _D), ("kb", "u1"), ("b", _D),
    ("ka", "u1"), ("a", _D)])
_ARROW_KEYS = dict(  # protobuf keys (field << 3 | wire type) and the fixed lengths
    key=0x3A, len=(0x8F, 0x01), pose_key=0x0A, pose_len=67, pos_key=0x0A, pos_len=27,
    kx=0x09, ky=0x11, kz=0x19, ori_key=0x12, ori_len=36, kqx=0x09, kqy=0x11, kqz=0x19,
    kqw=0x21, k2=0x11, k3=0x19, k4=0x21, k5=0x29, col_key=0x32, col_len=36, kr=0x09, kg=0x11,
    kb=0x19, ka=0x21)
assert _ARROW.itemsize == 3 + 143


def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        byte, n = n & 0x7F, n >> 7
        out.append(byte | (0x80 if n else 0))
        if not n:
            return bytes(out)


def arrows_field(xy: np.ndarray, yaw: np.ndarray, rgba: np.ndarray, length: float) -> bytes:
    """The arrows of a ``SceneEntity`` as protobuf bytes (its repeated field 7), built with
    numpy: an arrow of ``length`` per row, its base at ``xy`` (K, 2), along ``yaw`` (K,),
    coloured ``rgba`` (K, 4). What ``foxglove.messages.ArrowPrimitive`` encodes (the tests
    compare), about a hundred times faster for a flock."""
    rec = np.zeros(len(yaw), _ARROW)
    for name, value in _ARROW_KEYS.items():
        rec[name] = value
    rec["x"], rec["y"] = xy[:, 0], xy[:, 1]
    rec["qz"], rec["qw"] = np.sin(yaw / 2), np.cos(yaw / 2)
    width = 0.12 * length
    rec["shaft_length"], rec["head_length"] = 0.6 * length, 0.4 * length
    rec["shaft_diameter"], rec["head_diameter"] = width, 2.5 * width
    rec["r"], rec["g"], rec["b"], rec["a"] = rgba[:, 0], rgba[:, 1], rgba[:, 2], 1.0
    return rec.tobytes()


def scene_update(positions: np.ndarray, yaw: np.ndarray, stamp_ns: int, frame_id: str, *,
                 leaders=(), max_arrows: int = 2000, arrow_length: float = 0.6,
                 box_length: float | None = None) -> bytes:
    """The ``foxglove.SceneUpdate`` of one frame, encoded (protobuf bytes).

    positions (N, 2) in R, yaw (N,) θ_i in rad, stamp_ns the frame's sim time, frame_id its
    frame; leaders: particle indices marked (out-of-range ones ignored); arrow_length in R;
    box_length: the periodic box's side L (its outline is drawn), None in open space.
    """
    from foxglove.messages import (Color, LinePrimitive, LinePrimitiveLineType, Point3, Pose,
                                   Quaternion, SceneEntity, SceneUpdate, SpherePrimitive,
                                   Timestamp, Vector3)

    from .render import LEADER_RGB

    pos = np.asarray(positions, np.float64)
    th = np.asarray(yaw, np.float64)
    n = len(th)
    stamp = Timestamp(*divmod(int(stamp_ns), 1_000_000_000))
    lead = sorted({int(i) for i in leaders if 0 <= int(i) < n})
    idx = shown_indices(n, lead, max_arrows)
    # the arrow's base sits behind the particle so that the particle is at its middle
    half = np.stack([np.cos(th[idx]), np.sin(th[idx])], axis=1) * (arrow_length / 2)
    flock = SceneEntity(timestamp=stamp, frame_id=frame_id, id="flock").encode() + \
        arrows_field(pos[idx] - half, th[idx], heading_rgba(th[idx]), arrow_length)
    green = Color(r=LEADER_RGB[0] / 255, g=LEADER_RGB[1] / 255, b=LEADER_RGB[2] / 255, a=0.8)
    d = 0.9 * arrow_length
    entities = [SceneEntity(timestamp=stamp, frame_id=frame_id, id="leaders", spheres=[
        SpherePrimitive(pose=Pose(position=Vector3(x=float(pos[i, 0]), y=float(pos[i, 1]),
                                                   z=-0.05),
                                  orientation=Quaternion(w=1.0)),
                        size=Vector3(x=d, y=d, z=0.1 * d), color=green) for i in lead])]
    if box_length is not None:
        L = float(box_length)
        entities.append(SceneEntity(timestamp=stamp, frame_id=frame_id, id="box", lines=[
            LinePrimitive(type=LinePrimitiveLineType.LineLoop, thickness=1.5,
                          scale_invariant=True, pose=Pose(orientation=Quaternion(w=1.0)),
                          points=[Point3(x=x, y=y) for x, y in ((0, 0), (L, 0), (L, L), (0, L))],
                          color=Color(r=0.3, g=0.3, b=0.3, a=1.0))]))
    # SceneUpdate.entities is field 2: the flock's entity, then the others
    return b"\x12" + _varint(len(flock)) + flock + SceneUpdate(entities=entities).encode()


def centre_transform(positions: np.ndarray, stamp_ns: int, frame_id: str,
                     box_length: float | None = None):
    """``foxglove.FrameTransforms``: ``frame_id`` -> :data:`FLOCK_CENTRE` at the centre of mass
    (open space) or at the centre of the periodic box of side ``box_length``."""
    from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3

    if box_length is not None:
        cx = cy = float(box_length) / 2
    else:
        cx, cy = (float(v) for v in np.asarray(positions, np.float64).mean(axis=0))
    return FrameTransforms(transforms=[FrameTransform(
        timestamp=Timestamp(*divmod(int(stamp_ns), 1_000_000_000)), parent_frame_id=frame_id,
        child_frame_id=FLOCK_CENTRE, translation=Vector3(x=cx, y=cy, z=0.0),
        rotation=Quaternion(w=1.0))])
