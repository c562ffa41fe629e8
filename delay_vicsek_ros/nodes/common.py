"""Compatibility: the names ``nodes.common`` used to hold, re-exported from the modules that own
them now. New code imports from those modules:

* :mod:`.interface`   the topic table (names, types, QoS, directions), ``qos``, ``message_class``
* :mod:`.protocol`    the JSON messages and the one defensive parser (``load_json``)
* :mod:`.parameters`  schema -> ROS parameters, node-only parameters
* :mod:`.events`      ``Status`` (flock/status) and ``FrameAck`` (flock/ack)
* :mod:`.runtime`     ``ros_env``, ``ensure_localhost_default``, the executor and ``run_node``
* :mod:`.base`        ``FlockNode``, the nodes' base class (imports rclpy)
"""
from __future__ import annotations

from .events import FrameAck, Status  # noqa: F401
from .interface import *  # noqa: F401,F403
from .interface import INTERFACE, NodeError, QosMixin, TOPICS, message_class, qos, qos_for_topic  # noqa: F401
from .parameters import (_coerce, _descriptor, coerce_live_parameters,  # noqa: F401
                         declare_node_param, declare_sim_params, scenario_leaders,
                         validate_live_change)
from .protocol import (Ack, ProtocolError, command_dict, encode_ack, encode_commands,  # noqa: F401
                       load_json, parse_ack, parse_commands, parse_provenance, parse_status,
                       split_names, summarize_indices)
from .runtime import (ensure_localhost_default, make_executor, request_exit, ros_env,  # noqa: F401
                      run_node)
