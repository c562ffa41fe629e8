"""leader_controller: turns intent into leader commands for the simulator.

Scripted: at start it publishes the scenario's commands (``leader_rule``, ``turn_angle``,
``leader_start``, ``n_leaders`` -> ``engine.scenario_commands`` with the leader indices the
batch run draws from the seed) as one "script" message on flock/script (latched, so a
simulator that starts later still gets it).

Live: a user publishes by hand (units: rad, steps) on one ``leader/<topic>`` input per
registered leader rule — the rows of ``interface.LEADER_TOPICS``, generated from
``engine.parts.RULES`` (a rule with ``argument="angle"`` takes a std_msgs/Float64 φ, one with
``argument="none"`` a std_msgs/Empty) — or on leader/command (std_msgs/String, JSON
{"rule", "angle", "step" (absolute) or "in" (steps from now), "leaders" (optional)}, any rule).
The paper's: leader/turn_rate, leader/kick, leader/hold, leader/bias (Float64),
leader/release (Empty); docs/ros-interface.md lists them all. A topic's command takes effect
at step now + ``lead_steps``.

Teleop: leader/cmd_vel (geometry_msgs/Twist, what teleop_twist_keyboard, joysticks and
Foxglove's Teleop panel publish) turns the live leaders at ``angular.z`` rad/s, i.e. a ``turn``
command of ``angular.z x time_step`` rad per step; the other fields are ignored (the speed is a
model parameter). A message with the rate already held sends nothing; a new rate sends a new
turn. When no message came for ``cmd_vel_timeout`` seconds (steady clock) the leaders are
released (a ``release`` command). Any other live command takes the leaders over: the hold ends
without a release, and the next leader/cmd_vel message turns them again.

Names are relative to the node's namespace. "now" is the step of the latest ``clock`` message.
Every message is checked with ``protocol.simulator_accepts`` (what the simulator accepts) before
it is sent: a command the simulator would refuse is reported as ``command_rejected`` and not
sent. Every command sent is published on flock/commands (volatile: the QoS of a default
``ros2 topic pub``), numbered (``seq``: the simulator counts gaps as dropped messages) and
reported on flock/status as ``command_sent``. Only this node
subscribes to leader/*, so ``ros2 topic pub --once leader/kick ...`` (which publishes as soon as
one subscription matches) always reaches it.
"""
from __future__ import annotations

import sys
import time

import msg_tools

from ..engine import CommandError, LeaderCommand, scenario_commands
from . import interface
from .base import FlockNode
from .events import Status
from .parameters import declare_node_param, declare_sim_params, scenario_leaders
from .protocol import (command_dict, encode_commands, parse_commands, simulator_accepts,
                       split_names)
from .runtime import run_node


class LeaderControllerNode(FlockNode):
    def __init__(self, *, node_name: str = "leader_controller", qos_profiles=None, **kwargs):
        """``qos_profiles``: optional {kind: QoSProfile} replacing interface.qos(kind)."""
        super().__init__(node_name, qos_profiles=qos_profiles, **kwargs)
        from geometry_msgs.msg import Twist
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Empty, Float64, String

        self.params = declare_sim_params(self)
        p = self.params
        param = declare_node_param
        self.lead_steps = param(self, "lead_steps", 50, "live commands take effect this many steps "
                                "after the latest /clock step (margin for the trip to the "
                                "simulator: 0.1 s at 500 frames/s)", low=0, high=10**9)
        live = param(self, "live_leaders", "", "comma-separated particle indices driven by the "
                     "live topics; empty: the scenario's leaders (particle 0 if it has none)")
        self.script_enabled = param(self, "script", True, "publish the scenario's leader commands "
                                    "at start")
        self.cmd_vel_timeout = param(self, "cmd_vel_timeout", 0.5, "seconds (steady clock) without "
                                     "a leader/cmd_vel message before its turn is released",
                                     low=0.01, high=1e6)
        self.leaders = scenario_leaders(p)
        try:
            self.live_leaders = (tuple(int(s) for s in split_names(live)) if live
                                 else (self.leaders or (0,)))
        except ValueError:
            raise interface.NodeError(
                f"parameter 'live_leaders' = {live!r} must be comma-separated "
                f"particle indices in [0, {p.n_particles - 1}]") from None
        bad = [i for i in self.live_leaders if not 0 <= i < p.n_particles]
        if bad:
            raise interface.NodeError(f"parameter 'live_leaders' has indices {bad} out of range "
                                      f"[0, {p.n_particles - 1}]")
        self.now_step = 0
        self._seq = 0                 # live messages sent
        self._clock_seen = False
        self.status = Status(self)
        self._pub = self.create_publisher(String, interface.COMMANDS, self._qos("commands"))
        self._pub_script = self.create_publisher(String, interface.SCRIPT, self._qos("latched"))
        self.create_subscription(Clock, interface.CLOCK, self._on_clock, self._qos("frames", 1),
                                 raw=True)
        for rule, topic in interface.LEADER_TOPICS.items():     # one input per registered rule
            angle = topic.type == interface.ARGUMENT_TYPES["angle"]
            self.create_subscription(Float64 if angle else Empty, topic.name,
                                     self._rule_cb(rule, angle), self._qos("input"))
        self.create_subscription(String, interface.LEADER_COMMAND, self._on_command,
                                 self._qos("input"), raw=True)
        self._cmd_vel = None         # (angle per step held, steady time of the last message)
        self.create_subscription(Twist, interface.LEADER_CMD_VEL, self._on_cmd_vel,
                                 self._qos("input"))
        self.steady_timer(0.05, self._cmd_vel_watch)

        script = scenario_commands(p, self.leaders) if self.script_enabled else []
        self.script = script
        self._send(script, "script")

    # ------------------------------------------------------------------ inputs
    def _on_clock(self, data: bytes) -> None:
        try:
            ns = msg_tools.decode_clock(data)
            step, rem = divmod(ns, self.params.time_step_ns)
            if rem or ns < 0:     # not a frame time of this run: another publisher's
                raise msg_tools.MsgError(f"clock {ns} ns is not a non-negative multiple of "
                                         f"time_step_ns = {self.params.time_step_ns}")
            self.now_step = step
            if not self._clock_seen:       # tells a user (and the tests) "now" is known
                self._clock_seen = True
                self.status.event("clock_received", now=self.now_step)
        except msg_tools.MsgError as exc:
            self.status.event("message_rejected", topic=interface.CLOCK, reason=str(exc))

    def _rule_cb(self, rule: str, takes_angle: bool):
        def cb(msg) -> None:
            # (a Float64 is always a float; validate() rejects NaN, inf and |angle| > pi;
            # an Empty carries no angle: 0)
            angle = float(msg.data) if takes_angle else 0.0
            self._live(LeaderCommand(rule, angle, self.now_step + self.lead_steps,
                                     self.live_leaders))
        return cb

    def _on_command(self, data: bytes) -> None:
        try:
            _, cmds = parse_commands(data, default_leaders=self.live_leaders,
                                     current_step=self.now_step)
        except CommandError as exc:
            self.status.event("command_rejected", reason=str(exc), input=interface.LEADER_COMMAND)
            return
        for cmd in cmds:
            self._live(cmd)

    def _on_cmd_vel(self, msg) -> None:
        # (validate() rejects a non-finite rate and one above pi / time_step)
        angle = float(msg.angular.z) * self.params.time_step
        if self._cmd_vel is not None and angle == self._cmd_vel[0]:
            self._cmd_vel = (angle, time.monotonic())      # the rate held: nothing to send
            return
        cmd = LeaderCommand("turn", angle, self.now_step + self.lead_steps, self.live_leaders)
        if self._live(cmd, topic=interface.LEADER_CMD_VEL):
            self._cmd_vel = (angle, time.monotonic())

    def _cmd_vel_watch(self) -> None:
        if self._cmd_vel is None:
            return
        idle = time.monotonic() - self._cmd_vel[1]
        if idle > self.cmd_vel_timeout:
            self.status.event("cmd_vel_released", idle_s=round(idle, 3),
                              timeout_s=self.cmd_vel_timeout)
            self._live(LeaderCommand("release", 0.0, self.now_step + self.lead_steps,
                                     self.live_leaders))

    def _live(self, cmd: LeaderCommand, topic: str | None = None) -> bool:
        try:
            cmd.validate(self.params.n_particles)
        except CommandError as exc:
            self.status.event("command_rejected", reason=str(exc), now=self.now_step,
                              **({"input": topic} if topic else {}))
            return False
        if topic != interface.LEADER_CMD_VEL:
            self._cmd_vel = None      # another command takes the leaders over
        return self._send([cmd], "live")

    def _send(self, cmds: list[LeaderCommand], source: str) -> bool:
        """Publish ``cmds`` if the simulator accepts them (True), else report them (False)."""
        live = source == "live"
        try:
            text = encode_commands(cmds, source, self.get_name(),
                                   self._seq + 1 if live else None)
            data = msg_tools.encode_string(text)
            simulator_accepts(data, self.params.n_particles)
        except (CommandError, msg_tools.MsgError, ValueError) as exc:
            self.status.event("command_rejected", reason=str(exc), now=self.now_step)
            return False
        if live:
            self._seq += 1
        (self._pub_script if source == "script" else self._pub).publish(data)
        self.status.event("command_sent", source=source, now=self.now_step,
                          commands=[command_dict(c) for c in cmds])
        return True


def main(args: list[str] | None = None) -> int:
    return run_node(LeaderControllerNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
