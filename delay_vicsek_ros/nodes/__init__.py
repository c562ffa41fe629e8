"""ROS 2 (Jazzy) nodes: simulator, leader_controller, analyzer, recorder, foxglove_server, and
the ``demo`` sub-command that runs them as separate processes. See docs/ros-interface.md for
topics, services and parameters (the topic table itself is :mod:`.interface`). Importing this
package imports no rclpy (the CLI loads ``nodes.demo``).

Importing it loads the model's parts, the modules named in ``DELAY_VICSEK_PARTS`` included,
before any node module: a node is a program, and a plugin module that cannot be imported ends
it here with one line and exit status 2 (a node module imports the schema at its top, before
its error handling exists; the CLI reports the same error through its own).
"""
import sys as _sys

from ..engine.parts import PluginError as _PluginError, load_parts as _load_parts

try:
    _load_parts()
except _PluginError as _exc:
    _sys.stderr.write(f"error: {_exc}\n")
    _sys.stderr.flush()
    raise SystemExit(2) from None
