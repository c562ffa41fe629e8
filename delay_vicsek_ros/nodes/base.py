"""The base class of the four nodes: steady-clock timers, injected QoS profiles, the
discovery-range warning."""
from __future__ import annotations

import os

from rclpy.node import Node

from .interface import QosMixin
from .profile import profile_for
from .runtime import DISCOVERY

__all__ = ["FlockNode"]


class FlockNode(QosMixin, Node):
    """The base class of the four nodes.

    * ``qos_profiles``: optional {kind: QoSProfile} replacing interface.qos(kind).
    * :meth:`steady_timer`: pacing, timeouts and flush periods run on the steady clock, never on
      ROS time: with ``use_sim_time`` true, ROS time only moves with ``/clock``, which the
      simulator itself produces (a sim-time timer would deadlock it, or fire every frame).
    * Built inside a user's own process (after the user's ``rclpy.init()``), the node cannot
      change the discovery range any more; it logs a warning when the environment leaves it to
      rcl's SUBNET default (call :func:`ensure_localhost_default` before ``rclpy.init()``).
    """

    def __init__(self, node_name: str, *, qos_profiles=None, **kwargs):
        super().__init__(node_name, **kwargs)
        from rclpy.clock import Clock, ClockType

        self._qos_profiles = dict(qos_profiles or {})
        self.steady_clock = Clock(clock_type=ClockType.STEADY_TIME)
        self.prof = profile_for(self)       # (a no-op unless DELAY_VICSEK_PROFILE is set)
        if not os.environ.get(DISCOVERY, "").strip():
            self.get_logger().warning(
                f"{DISCOVERY} is not set: rcl discovers over the SUBNET; set it to LOCALHOST "
                "before rclpy.init() (runtime.ensure_localhost_default) for loopback only")

    def steady_timer(self, period_s: float, callback, *, autostart: bool = True):
        return self.create_timer(period_s, callback, clock=self.steady_clock,
                                 autostart=autostart)
