"""Message definitions and type hashes of the standard ROS 2 Jazzy messages the project uses.

A bag writer needs, for every message type, its full ``ros2msg`` definition text (the schema of
the MCAP channel) and its RIHS01 type-description hash (``type_description_hash`` in
``metadata.yaml``, ``topic_type_hash`` in the MCAP channel metadata).

They are kept here as constants so that writing a bag needs no ROS install and the bytes never
depend on the installed version of a generator. The text has the layout rosbag2's MCAP plugin and
rosbags produce: the root definition, then each dependency once, depth-first, after a line of 80
``=`` and a ``MSG: pkg/Type`` line. ``tests/test_bag.py`` checks every entry against
``rosbags.typesys`` (``generate_msgdef``, ``hash_rihs01``) and the hashes against the ``.json``
type descriptions shipped by the message packages.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Mapping, NamedTuple

__all__ = [
    "MsgDefinition",
    "MSG_DEFINITIONS",
    "POSE_ARRAY",
    "STRING",
    "FLOAT64",
    "INT64",
    "FLOAT64_MULTI_ARRAY",
    "CLOCK",
    "VECTOR3_STAMPED",
    "POINT_STAMPED",
    "get_definition",
]

POSE_ARRAY = "geometry_msgs/msg/PoseArray"
STRING = "std_msgs/msg/String"
FLOAT64 = "std_msgs/msg/Float64"
INT64 = "std_msgs/msg/Int64"
FLOAT64_MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"
CLOCK = "rosgraph_msgs/msg/Clock"
VECTOR3_STAMPED = "geometry_msgs/msg/Vector3Stamped"
POINT_STAMPED = "geometry_msgs/msg/PointStamped"


class MsgDefinition(NamedTuple):
    """What a bag needs to know about one message type."""

    name: str  # "geometry_msgs/msg/PoseArray"
    text: str  # full ros2msg definition (MCAP schema data)
    type_hash: str  # "RIHS01_<64 hex>"
    encoding: str = "ros2msg"  # MCAP schema encoding


_SEPARATOR = "=" * 80 + "\n"

# Bare field lists of each (sub)message, comments and defaults stripped.
_FIELDS = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
    "geometry_msgs/Pose": "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    "std_msgs/MultiArrayDimension": "string label\nuint32 size\nuint32 stride\n",
    "std_msgs/MultiArrayLayout": "std_msgs/MultiArrayDimension[] dim\nuint32 data_offset\n",
}


def _full_text(root: str, *dependencies: str) -> str:
    return root + "".join(f"{_SEPARATOR}MSG: {dep}\n{_FIELDS[dep]}" for dep in dependencies)


_HEADER_DEPS = ("std_msgs/Header", "builtin_interfaces/Time")

_ALL = (
    MsgDefinition(
        POSE_ARRAY,
        _full_text("std_msgs/Header header\ngeometry_msgs/Pose[] poses\n", *_HEADER_DEPS,
                   "geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion"),
        "RIHS01_af0cc36d190e104d546d168d6b39df04fa4b4ccecf59cb4c9ed328d3d5004aa0",
    ),
    MsgDefinition(
        STRING,
        "string data\n",
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
    ),
    MsgDefinition(
        FLOAT64,
        "float64 data\n",
        "RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a",
    ),
    MsgDefinition(
        INT64,
        "int64 data\n",
        "RIHS01_8cd1048c2f186b6bd9a92472dc1ce51723c0833a221e2b7aecfff111774f4b49",
    ),
    MsgDefinition(
        FLOAT64_MULTI_ARRAY,
        _full_text("std_msgs/MultiArrayLayout layout\nfloat64[] data\n",
                   "std_msgs/MultiArrayLayout", "std_msgs/MultiArrayDimension"),
        "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f",
    ),
    MsgDefinition(
        CLOCK,
        _full_text("builtin_interfaces/Time clock\n", "builtin_interfaces/Time"),
        "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564",
    ),
    MsgDefinition(
        VECTOR3_STAMPED,
        _full_text("std_msgs/Header header\ngeometry_msgs/Vector3 vector\n", *_HEADER_DEPS,
                   "geometry_msgs/Vector3"),
        "RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a",
    ),
    MsgDefinition(
        POINT_STAMPED,
        _full_text("std_msgs/Header header\ngeometry_msgs/Point point\n", *_HEADER_DEPS,
                   "geometry_msgs/Point"),
        "RIHS01_4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897",
    ),
)

#: Read-only registry: type name -> :class:`MsgDefinition`.
MSG_DEFINITIONS: Mapping[str, MsgDefinition] = MappingProxyType({d.name: d for d in _ALL})


def get_definition(msgtype: str) -> MsgDefinition | None:
    """Definition of ``msgtype`` ("pkg/msg/Type"): from :data:`MSG_DEFINITIONS`, else generated
    by rosbags' ROS 2 Jazzy typestore (any standard message), else ``None``."""
    known = MSG_DEFINITIONS.get(msgtype)
    if known is not None:
        return known
    try:
        from rosbags.typesys import Stores, get_typestore  # lazy: ~0.2 s to build the store
    except ImportError:  # pragma: no cover - rosbags is a declared dependency
        return None
    store = get_typestore(Stores.ROS2_JAZZY)
    if msgtype not in store.types:
        return None
    text, _ = store.generate_msgdef(msgtype, ros_version=2)
    return MsgDefinition(msgtype, text, store.hash_rihs01(msgtype))
