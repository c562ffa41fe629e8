"""A flock frame as Foxglove scene messages (``foxglove.messages``, PyPI ``foxglove-sdk``).

Pure conversion, no ROS and no server: arrays in, Foxglove messages out (the server node,
:mod:`..nodes.foxglove_server`, logs them). Units are the model's (lengths in R, the interaction
radius; angles in rad).

* :func:`scene_update`: one ``foxglove.SceneUpdate`` with the entity ``flock`` (one arrow per
  shown particle at (x, y, 0) along its heading θ_i, coloured by θ_i with the same cyclic map as
  the movies, ``render.heading_cmap``), the entity ``leaders`` (a sphere in the movies' leader
  green, ``render.LEADER_RGB``, under each leader) and, in a periodic box, the entity ``box``
  (its outline).
* :func:`centre_transform`: the ``foxglove.FrameTransforms`` that places the frame
  ``flock_centre`` at the flock's centre of mass (open space) or the box centre (periodic), for a
  3D panel that follows the flock.

The cost grows with the arrows (≈ 7 µs per arrow on one core): :func:`shown_indices` caps them
at ``max_arrows`` (every k-th particle, leaders always).
"""
from __future__ import annotations

import functools
import math

import numpy as np

__all__ = ["SCENE", "SCENE_TF", "FLOCK_CENTRE", "shown_indices", "heading_rgba", "scene_update",
           "centre_transform"]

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


def scene_update(positions: np.ndarray, yaw: np.ndarray, stamp_ns: int, frame_id: str, *,
                 leaders=(), max_arrows: int = 2000, arrow_length: float = 0.6,
                 box_length: float | None = None):
    """The ``foxglove.SceneUpdate`` of one frame.

    positions (N, 2) in R, yaw (N,) θ_i in rad, stamp_ns the frame's sim time, frame_id its
    frame; leaders: particle indices marked (out-of-range ones ignored); arrow_length in R;
    box_length: the periodic box's side L (its outline is drawn), None in open space.
    """
    from foxglove.messages import (ArrowPrimitive, Color, LinePrimitive, LinePrimitiveLineType,
                                   Point3, Pose, Quaternion, SceneEntity, SceneUpdate,
                                   SpherePrimitive, Timestamp, Vector3)

    pos = np.asarray(positions, np.float64)
    th = np.asarray(yaw, np.float64)
    n = len(th)
    stamp = Timestamp(*divmod(int(stamp_ns), 1_000_000_000))
    lead = sorted({int(i) for i in leaders if 0 <= int(i) < n})
    idx = shown_indices(n, lead, max_arrows)
    rgba = heading_rgba(th[idx])
    qz, qw = np.sin(th[idx] / 2), np.cos(th[idx] / 2)
    shaft, head = 0.6 * arrow_length, 0.4 * arrow_length
    width = 0.12 * arrow_length
    # the arrow's base sits behind the particle so that the particle is at its middle
    hx, hy = np.cos(th[idx]) * arrow_length / 2, np.sin(th[idx]) * arrow_length / 2
    xs, ys = (pos[idx, 0] - hx).tolist(), (pos[idx, 1] - hy).tolist()
    arrows = [ArrowPrimitive(pose=Pose(position=Vector3(x=x, y=y, z=0.0),
                                       orientation=Quaternion(x=0.0, y=0.0, z=z, w=w)),
                             shaft_length=shaft, shaft_diameter=width, head_length=head,
                             head_diameter=2.5 * width, color=Color(r=r, g=g, b=b, a=1.0))
              for x, y, z, w, (r, g, b, _) in zip(xs, ys, qz.tolist(), qw.tolist(),
                                                  rgba.tolist())]
    entities = [SceneEntity(timestamp=stamp, frame_id=frame_id, id="flock", arrows=arrows)]
    from .render import LEADER_RGB

    green = Color(r=LEADER_RGB[0] / 255, g=LEADER_RGB[1] / 255, b=LEADER_RGB[2] / 255, a=0.8)
    d = 0.9 * arrow_length
    entities.append(SceneEntity(timestamp=stamp, frame_id=frame_id, id="leaders", spheres=[
        SpherePrimitive(pose=Pose(position=Vector3(x=float(pos[i, 0]), y=float(pos[i, 1]),
                                                   z=-0.05),
                                  orientation=Quaternion(w=1.0)),
                        size=Vector3(x=d, y=d, z=0.1 * d), color=green) for i in lead]))
    if box_length is not None:
        L = float(box_length)
        entities.append(SceneEntity(timestamp=stamp, frame_id=frame_id, id="box", lines=[
            LinePrimitive(type=LinePrimitiveLineType.LineLoop, thickness=1.5,
                          scale_invariant=True, pose=Pose(orientation=Quaternion(w=1.0)),
                          points=[Point3(x=x, y=y) for x, y in ((0, 0), (L, 0), (L, L), (0, L))],
                          color=Color(r=0.3, g=0.3, b=0.3, a=1.0))]))
    return SceneUpdate(entities=entities)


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
