"""numpy <-> ROS 2 message conversion for the delay Vicsek project: CDR codecs and MCAP bags.

ROS-free: the codecs are numpy/struct (the PoseArray's loops over its poses are compiled with
numba, :mod:`msg_tools._pose_kernels`), the bags use the ``mcap`` library. Message classes
(rclpy, geometry_msgs, ...) appear only in the tests, as the byte-level oracle.

- :mod:`msg_tools.cdr`: encode/decode PoseArray (flock poses) and the small standard messages,
  byte-identical to ``rclpy.serialization.serialize_message`` (padding bytes are zeros here).
- :mod:`msg_tools.definitions`: message definition text and RIHS01 hash of each type.
- :mod:`msg_tools.bag_writer`: writes rosbag2 (Jazzy, metadata version 9) bags with MCAP storage
  without ROS; sim-time stamps only, byte-identical for the same messages.
- :mod:`msg_tools.bag_reader`: reads rosbag2 MCAP bags, checking CRCs and counts; crash-recovery
  reading; a PoseArray topic as arrays.
- :mod:`msg_tools.qos`: the offered-QoS profiles recorded for a bag's topics (``QOS_PRESETS``).
- :mod:`msg_tools.metadata_yaml`: rosbag2 metadata YAML, written (yaml-cpp block style) and a
  metadata.yaml read back and checked.
"""

from .bag_reader import BagMessage, BagReader, PoseSeries, RecoveryInfo, read_pose_frames
from .bag_writer import BagWriter
from .cdr import (
    CDR_HEADER,
    CODECS,
    STAMP_NS_MAX,
    STAMP_NS_MIN,
    Codec,
    PoseArrayLayout,
    PoseFrame,
    StampedVector,
    decode_clock,
    decode_float64,
    decode_float64_multi_array,
    decode_int64,
    decode_point_stamped,
    decode_pose_array,
    pose_array_mean_heading,
    decode_string,
    decode_vector3_stamped,
    encode_clock,
    encode_float64,
    encode_float64_multi_array,
    encode_int64,
    encode_point_stamped,
    encode_pose_array,
    encode_pose_array_yaw,
    encode_string,
    encode_vector3_stamped,
    pose_array_layout,
    split_stamp,
    yaw_quaternion,
)
from .definitions import (
    CLOCK,
    FLOAT64,
    FLOAT64_MULTI_ARRAY,
    INT64,
    MSG_DEFINITIONS,
    POINT_STAMPED,
    POSE_ARRAY,
    STRING,
    VECTOR3_STAMPED,
    MsgDefinition,
    get_definition,
)
from .errors import BagError, MsgError
from .qos import QOS_PRESETS

__all__ = [
    "MsgError", "BagError",
    # cdr
    "CDR_HEADER", "CODECS", "Codec", "PoseFrame", "StampedVector", "STAMP_NS_MIN", "STAMP_NS_MAX",
    "split_stamp", "yaw_quaternion",
    "encode_pose_array", "encode_pose_array_yaw", "decode_pose_array", "pose_array_mean_heading",
    "PoseArrayLayout", "pose_array_layout",
    "encode_string", "decode_string", "encode_float64", "decode_float64",
    "encode_int64", "decode_int64", "encode_float64_multi_array", "decode_float64_multi_array",
    "encode_clock", "decode_clock", "encode_vector3_stamped", "decode_vector3_stamped",
    "encode_point_stamped", "decode_point_stamped",
    # definitions
    "MsgDefinition", "MSG_DEFINITIONS", "get_definition",
    "POSE_ARRAY", "STRING", "FLOAT64", "INT64", "FLOAT64_MULTI_ARRAY", "CLOCK",
    "VECTOR3_STAMPED", "POINT_STAMPED",
    # bag
    "BagWriter", "BagReader", "BagMessage", "PoseSeries", "RecoveryInfo", "QOS_PRESETS",
    "read_pose_frames",
]
