"""simulator: the delay-Vicsek engine as a ROS 2 node.

Publishes every ``record_every``-th step as flock/poses (PoseArray CDR bytes from msg_tools,
identical to the frames of the batch bag of the same config and seed), clock (sim time of that
frame), flock/provenance (latched, at the start of each run, with the run's ``run_id``) and
flock/status (JSON events). Leader commands arrive on flock/commands (live) and flock/script
(the scenario's, latched) and are scheduled in the engine for the step they name. Topic names
are relative: ``-r __ns:=/flockA`` moves them all.

Flow control: with ``consumers: "analyzer,recorder"`` (node names, relative to the simulator's
namespace, or fully qualified) no frame is published before those nodes are subscribed and have
said hello on flock/ack, and never more than ``max_in_flight`` frames beyond what each of them
has acknowledged, so a reliable subscriber with a queue of ``queue_depth`` >= ``max_in_flight``
frames cannot lose a frame however fast the engine runs. Acks of another run (another
simulator, an earlier process) are ignored; an ack of more frames than this node has published
is refused ("ack_rejected": it would open the flow control). The decisions are
:class:`.flow_control.FlowControl`'s (no ROS in it); the node feeds it the acks and asks it
before each frame.

Run states (:class:`RunState`): waiting (for consumers / the script) -> paused -> running <->
paused -> finished; ~/reset goes back to waiting.

Commands: every message on flock/commands and flock/script goes through
``protocol.simulator_accepts`` (the function the leader_controller checks its messages with
before it sends them). A sender that numbers its messages (``seq``, as the leader_controller
does) has the gaps in its sequence counted as dropped ("commands_dropped"); ``finished``
reports the messages received, rejected and dropped.

Pacing (``rate_hz``), timeouts and housekeeping run on the steady clock: with ``use_sim_time``
true the node's ROS time follows the clock it publishes itself, and nothing waits on it.

    python -m delay_vicsek_ros.nodes.simulator --ros-args --params-file config/sudden_turn.yaml \\
        -p rate_hz:=50.0

Services (std_srvs/Trigger): ~/start, ~/pause, ~/step (one frame), ~/reset (back to step 0 with
the scenario's scripted commands; stays paused).
"""
from __future__ import annotations

import json
import sys
import time
import uuid
from enum import Enum

from rcl_interfaces.msg import SetParametersResult

import msg_tools

from ..batch import provenance
from ..engine import CommandError, LeaderCommand, Simulation
from . import interface
from . import parameters as node_parameters
from .base import FlockNode
from .events import Status
from .flow_control import FlowControl
from .protocol import command_dict, parse_ack, simulator_accepts, split_names
from .runtime import request_exit, run_node, wait_delivered


#: the largest gap in a sender's numbering (``seq``) counted as messages dropped
MAX_COMMAND_GAP = 100_000


def new_run_id() -> str:
    return uuid.uuid4().hex[:12]


class RunState(Enum):
    """The simulator's run: WAITING (for the consumers and the script, or for ~/start) ->
    PAUSED (the run has begun: its provenance is out) <-> RUNNING -> FINISHED (after the last
    frame); ~/reset goes back to WAITING. The value is the state's name in service replies."""

    WAITING = "waiting"
    PAUSED = "paused"
    RUNNING = "running"
    FINISHED = "finished"


class SimulatorNode(FlockNode):
    """The engine behind topics and services; run states :class:`RunState`, flow control
    :attr:`flow` (a :class:`.flow_control.FlowControl`)."""

    def __init__(self, *, node_name: str = "simulator", qos_profiles=None, **kwargs):
        """``qos_profiles``: optional {kind: QoSProfile} replacing interface.qos(kind)."""
        super().__init__(node_name, qos_profiles=qos_profiles, **kwargs)
        from rosgraph_msgs.msg import Clock
        from geometry_msgs.msg import PoseArray
        from std_msgs.msg import String
        from std_srvs.srv import Trigger

        self.params = node_parameters.declare_sim_params(self, live=True)
        p = self.params
        param = node_parameters.declare_node_param
        self.rate_hz = param(self, "rate_hz", 0.0, "frames per second of wall time; 0 = as fast as "
                             "possible (flow control permitting)", low=0.0, high=1e6)
        self.autostart = param(self, "autostart", True, "start as soon as the consumers and the "
                               "script are there; false: wait for the ~/start service")
        consumers = split_names(param(
            self, "consumers", "", "comma-separated node names (e.g. 'analyzer,recorder'; "
            "relative to this node's namespace, or fully qualified) that must be subscribed to "
            "flock/poses before the first frame and whose acks on flock/ack gate publishing "
            "(flow control); empty: none"))
        ns = self.get_namespace().rstrip("/")
        consumers = [c if c.startswith("/") else f"{ns}/{c}" for c in consumers]
        self.min_subscribers = param(self, "min_subscribers", 0, "do not start before "
                                     "/flock/poses has at least this many matched subscriptions",
                                     low=0, high=1000)
        max_in_flight = param(self, "max_in_flight", interface.MAX_IN_FLIGHT, "frames a consumer "
                              "may be behind its last ack before publishing pauses", low=1,
                              high=100000)
        ack_timeout = param(self, "ack_timeout", 10.0, "seconds without an ack from a lagging "
                            "consumer before it is dropped from flow control (status "
                            "'consumer_lost')", low=0.1, high=1e6)
        self.queue_depth = param(self, "queue_depth", interface.FRAME_DEPTH, "KEEP_LAST depth of "
                                 "/flock/poses and /clock", low=1, high=100000)
        self.wait_for_script = param(self, "wait_for_script", False, "do not start before a "
                                     "'script' message has arrived on flock/script (from the "
                                     "leader_controller), so scripted commands at step 0 are "
                                     "on time")
        self.schedule_scenario = param(self, "schedule_scenario", False, "schedule the "
                                       "scenario's own leader commands (leader_rule, turn_angle, "
                                       "leader_start) without a leader_controller; do not combine "
                                       "with a scripted leader_controller (the command would be "
                                       "applied twice)")
        self.exit_on_finish = param(self, "exit_on_finish", False, "after the last step, wait "
                                    "until every consumer acknowledged every frame (and, if it "
                                    "follows flock/provenance, names this run in its ack), then "
                                    "exit (status 0)")
        self.progress_period = param(self, "progress_period", 0.0, "log a progress line every so "
                                     "many wall seconds while running; 0 = never", low=0.0,
                                     high=1e6)
        if max_in_flight > self.queue_depth:
            raise interface.NodeError(
                f"parameter 'max_in_flight' = {max_in_flight} exceeds queue_depth = "
                f"{self.queue_depth}: frames could be dropped from the publisher's queue; valid "
                f"range [1, {self.queue_depth}]")

        self.add_pre_set_parameters_callback(node_parameters.coerce_live_parameters)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)

        frames = self._qos("frames", self.queue_depth)
        self._pub_poses = self.create_publisher(PoseArray, interface.POSES, frames)
        self._pub_clock = self.create_publisher(Clock, interface.CLOCK, frames)
        self._pub_prov = self.create_publisher(String, interface.PROVENANCE, self._qos("latched"))
        self.run_id = new_run_id()
        self.status = Status(self)
        self.status.run_id = self.run_id
        # every run of this node goes into flow.runs (acks that name one of them count)
        self.flow = FlowControl(consumers, max_in_flight, ack_timeout, self.status,
                                runs=(self.run_id,))
        self.create_subscription(String, interface.COMMANDS, self._on_commands,
                                 self._qos("commands"), raw=True)
        self.create_subscription(String, interface.SCRIPT, self._on_commands, self._qos("latched"),
                                 raw=True)
        self.create_subscription(String, interface.ACK, self._on_ack, self._qos("ack", 50),
                                 raw=True)
        for name, cb in (("start", self._srv_start), ("pause", self._srv_pause),
                         ("step", self._srv_step), ("reset", self._srv_reset)):
            self.create_service(Trigger, f"~/{name}", cb)

        self.sim = Simulation(p, commands=[])
        self.leaders = tuple(int(i) for i in self.sim.leaders)
        self._script: list[LeaderCommand] = []      # scripted commands (replayed on reset)
        self._script_seen = False
        if self.schedule_scenario:
            from ..engine import scenario_commands
            self._script = scenario_commands(p, self.sim.leaders)
            self._script_seen = True
        for cmd in self._script:
            self.sim.schedule(cmd)
        self._seq: dict[str, int] = {}    # sender -> the last seq of its command messages
        self.command_messages = {"received": 0, "rejected": 0, "dropped": 0}
        self._run_frames = 0           # frames of the current run
        self._frames = None            # the engine's iterate() generator of the current run
        self._published_through = -1   # step of the last frame published in this run
        self._state = RunState.WAITING
        self._start_requested = self.autostart
        self._timer = None
        self.done = False
        self.exit_status = 0
        self._t_start = None
        self._last_progress = 0.0
        self._waiting_for = None
        self._check_timer = self.steady_timer(0.05, self._check)
        self.status.event("ready", n_particles=p.n_particles, steps=p.steps,
                          record_every=p.record_every, n_leaders=len(self.leaders),
                          consumers=self.flow.consumers, rate_hz=self.rate_hz)

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, parameters) -> SetParametersResult:
        new, reason = node_parameters.validate_live_change(self.params, parameters)
        if new is None:
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, parameters) -> None:
        for prm in parameters:
            if prm.name == "noise" and prm.value != self.sim.noise_amplitude:
                self.sim.set_noise(prm.value)
                self.params = self.sim.params
                # the next update t -> t+1 uses it: h(t+1) is the first state it shapes
                self.status.event("noise_changed", noise=self.sim.noise_amplitude,
                                  from_step=self.sim.step_index + 1)

    # ------------------------------------------------------------------ commands
    def _on_commands(self, data: bytes) -> None:
        self.command_messages["received"] += 1
        try:
            msg = simulator_accepts(data, self.params.n_particles)
        except CommandError as exc:
            self.command_messages["rejected"] += 1
            self.status.event("command_rejected", reason=str(exc), step=self.sim.step_index)
            return
        if msg.seq is not None and msg.node is not None:
            self._count_gap(msg.node, msg.seq)
        source, cmds = msg.source, msg.commands
        if source == "script":
            self._script_seen = True
        for cmd in cmds:
            if source == "script":
                self._script.append(cmd)
            self._schedule(cmd, source)

    def _count_gap(self, sender: str, seq: int) -> None:
        """Messages of ``sender`` numbered between its last ``seq`` and this one never arrived
        (a keep-last queue overflowed under a flood): counted and reported. A jump of more than
        MAX_COMMAND_GAP is no loss (no sender sends that many commands between two that
        arrive): its numbering jumped (a foreign or a restarted sender); reported, not
        counted, and the count of dropped messages stays a number every reader takes."""
        last = self._seq.get(sender)
        if last is not None and seq > last + 1 + MAX_COMMAND_GAP:
            self.status.throttled("seq_jump", key=sender, sender=sender,
                                  reason=f"the seq of {sender} jumped from {last} to {seq}: "
                                         f"more than {MAX_COMMAND_GAP} messages apart, not "
                                         "counted as dropped")
        elif last is not None and seq > last + 1:
            lost = seq - last - 1
            self.command_messages["dropped"] += lost
            self.status.throttled("commands_dropped", lost, key=sender, sender=sender,
                                  reason=f"messages {last + 1}..{seq - 1} of {sender} never "
                                         f"arrived (a flood overflowed the {interface.COMMANDS} "
                                         "queue)")
        if last is None or last < seq <= last + 1 + MAX_COMMAND_GAP or seq == 1:
            if sender in self._seq or len(self._seq) < 1000:
                self._seq[sender] = seq

    def _schedule(self, cmd: LeaderCommand, source: str) -> None:
        """Schedule ``cmd``; one for a step whose frame is already out takes effect at the next
        step (reported as late)."""
        if cmd.step <= self._published_through:
            late = LeaderCommand(cmd.rule, cmd.angle, self._published_through + 1, cmd.leaders)
            self.status.event("command_late", command=command_dict(cmd),
                              requested_step=cmd.step, applied_step=late.step,
                              reason=f"step {cmd.step} was already published")
            cmd = late
        self.sim.schedule(cmd)
        self.status.event("command_scheduled", source=source, command=command_dict(cmd))

    # ------------------------------------------------------------------ flow control
    def _on_ack(self, data: bytes) -> None:
        self.prof.start()
        try:
            ack = parse_ack(data)
        except CommandError as exc:
            self.status.event("message_rejected", topic=interface.ACK, reason=str(exc))
            return
        finally:
            self.prof.mark("acks")
        if not self.flow.take(ack):
            return
        if self._state is RunState.RUNNING and self._timer is not None \
                and self._timer.is_canceled() and self.flow.may_publish():
            self._timer.reset()
        self.prof.mark("acks")

    def _missing(self) -> list[str]:
        """What the run still waits for before its first frame."""
        missing = []
        consumers = self.flow.consumers
        if consumers:
            # the frames, and the events that say which run they belong to and which commands
            # took effect (transient local, but only a matched subscriber gets them before a
            # simulator with exit_on_finish is gone)
            topics = (self._pub_poses.topic_name, self.status.publisher.topic_name)
            subs = {t: self._subscriber_nodes(t) for t in topics}
            for name in consumers:
                if not self.flow.said_hello(name):
                    missing.append(f"{name} (no hello on {interface.ACK})")
                missing += [f"{name} (not subscribed to {t})" for t in topics
                            if name not in subs[t]]
        need = max(len(consumers), self.min_subscribers)
        if self._pub_poses.get_subscription_count() < need:
            missing.append(f"{need} matched subscriptions of {interface.POSES} "
                           f"(have {self._pub_poses.get_subscription_count()})")
        if self.wait_for_script and not self._script_seen:
            missing.append(f"the leader script on {interface.SCRIPT}")
        return missing

    def _subscriber_nodes(self, topic: str) -> set[str]:
        """The fully qualified names of the nodes subscribed to ``topic`` (the graph's view)."""
        return {f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                for i in self.get_subscriptions_info_by_topic(topic)}

    def _not_done(self) -> list[str]:
        """The consumers an exit_on_finish still waits for: those (not lost) that have not
        acknowledged every frame, and those subscribed to flock/provenance whose ack does not yet
        name this run. A consumer names the run once it has taken its provenance (the recorder:
        written into the bag's custom_data); the provenance is latched, but a simulator that is
        gone cannot deliver it to a subscription that matched late, nor its flock/status events
        that announce the run."""
        if not self.flow.active():
            return []
        return self.flow.pending(self.run_id, self._subscriber_nodes(self._pub_prov.topic_name))

    # ------------------------------------------------------------------ run control
    def _check(self) -> None:
        """Slow housekeeping timer (20 Hz): start when ready, progress, finish/exit."""
        if self._state is RunState.WAITING and self._start_requested:
            missing = self._missing()
            if missing:
                if missing != self._waiting_for:
                    self._waiting_for = missing
                    self.status.event("waiting", waiting_for=missing)
                return
            self._begin_run()
            self._go()
        elif self._state is RunState.RUNNING:
            if self.progress_period > 0 and self._published_through >= 0:
                now = time.monotonic()
                if now - self._last_progress >= self.progress_period:
                    self._last_progress = now
                    self.get_logger().info(
                        f"progress step={self._published_through}/{self.params.steps} "
                        f"fps={self._fps():.1f}")
            if self._timer is not None and self._timer.is_canceled() and self.flow.may_publish():
                self._timer.reset()   # an ack timeout dropped a consumer
        elif self._state is RunState.FINISHED and self.exit_on_finish:
            pending = self._not_done()
            waited = time.monotonic() - self._t_finished
            if not pending or waited > self.flow.ack_timeout:
                if pending:
                    self.status.event("consumer_lost", consumer=",".join(pending),
                                      reason="final frames not acknowledged, or this run's "
                                             f"provenance not followed, after "
                                             f"{self.flow.ack_timeout:g} s")
                request_exit(self, "finished")

    def shutdown(self, executor) -> None:
        """Before the process exits: every matched reliable subscriber (the recorder, the
        analyzer) has what was published — the last frames, their clock, the closing events
        (``finished``). The consumers' acks say only that they handled the frames: without this
        the bag could lack the run's last clock value and the simulator's ``finished``."""
        wait_delivered((self._pub_poses, self._pub_clock, self.status.publisher,
                        self._pub_prov), 2.0)

    def _begin_run(self) -> None:
        p = self.params
        self._frames = self.sim.iterate(p.steps, p.record_every)
        self._published_through = -1
        self._run_frames = 0
        cmds = sorted(self.sim.pending, key=lambda c: c.step)
        prov = dict(provenance(p, self.sim.leaders, cmds, source="live"), run_id=self.run_id)
        self._pub_prov.publish(msg_tools.encode_string(json.dumps(prov, sort_keys=True)))
        self._t_start = time.monotonic()
        self._state = RunState.PAUSED

    def _go(self) -> None:
        if self._state is not RunState.PAUSED:
            return
        self._state = RunState.RUNNING
        period = 1.0 / self.rate_hz if self.rate_hz > 0 else 0.0
        if self._timer is None or self._timer.timer_period_ns != int(period * 1e9):
            if self._timer is not None:
                self.destroy_timer(self._timer)
            self._timer = self.steady_timer(period, self._tick)
        else:
            self._timer.reset()
        self.status.event("started", step=max(self._published_through, 0),
                          rate_hz=self.rate_hz)

    def _halt(self) -> None:
        if self._timer is not None:
            self._timer.cancel()

    def _tick(self) -> None:
        self.prof.start()
        if self._state is not RunState.RUNNING:
            self._halt()
            return
        if not self.flow.may_publish():
            if self.rate_hz == 0:
                self._halt()      # resumed by the next ack (no busy loop)
            self.prof.mark("flow_control")
            return
        self.prof.mark("flow_control")
        self._publish_frame()

    def _publish_frame(self) -> bool:
        """Advance to the next frame and publish it; False when the run is over."""
        sim, p, prof = self.sim, self.params, self.prof
        n_applied = len(sim.applied)
        try:
            step, pos, head = next(self._frames)
        except StopIteration:
            self._finish()
            return False
        prof.mark("engine")
        stamp = p.stamp_ns(step)
        # the events first: the analyzer learns σ and the kicks from them before the frame
        for a in sim.applied[n_applied:]:
            self.status.event("command_applied", command=command_dict(a.command),
                              applied_step=a.applied_step)
        frame = msg_tools.encode_pose_array(pos, head, stamp, p.frame_id)
        prof.mark("events_encode")
        self._pub_poses.publish(frame)
        prof.mark("publish_poses")
        self._pub_clock.publish(msg_tools.encode_clock(stamp))
        prof.mark("publish_clock")
        prof.frame()
        self.flow.frame_published(self.run_id, stamp)
        self._run_frames += 1
        self._published_through = step
        if step >= p.steps - p.steps % p.record_every:
            # the generator has nothing left: finish now rather than at the next tick
            self._finish()
        return True

    def _fps(self) -> float:
        dt = time.monotonic() - self._t_start if self._t_start else 0.0
        return self._run_frames / dt if dt > 0 else 0.0

    def _finish(self) -> None:
        if self._state is RunState.FINISHED:
            return
        self._halt()
        wall = time.monotonic() - self._t_start
        self._state = RunState.FINISHED
        self._t_finished = time.monotonic()
        self.status.event("finished", step=self._published_through, frames=self._run_frames,
                          wall_s=round(wall, 4), fps=round(self._fps(), 2),
                          warnings=self.status.warnings(),
                          command_messages=dict(self.command_messages))

    # ------------------------------------------------------------------ services
    def _srv_start(self, request, response):
        if self._state is RunState.FINISHED:
            response.success, response.message = False, "run finished; call ~/reset first"
        elif self._state is RunState.RUNNING:
            response.success, response.message = True, "already running"
        elif self._state is RunState.WAITING:
            self._start_requested = True
            response.success = True
            response.message = "starting as soon as ready: " + (", ".join(self._missing())
                                                                 or "now")
        else:
            self._go()
            response.success, response.message = True, f"running from step " \
                f"{max(self._published_through, 0)}"
        return response

    def _srv_pause(self, request, response):
        if self._state is RunState.RUNNING:
            self._halt()
            self._state = RunState.PAUSED
            self.status.event("paused", step=self._published_through)
            response.success, response.message = True, f"paused at step {self._published_through}"
        else:
            if self._state is RunState.WAITING:
                self._start_requested = False
            response.success, response.message = True, f"not running ({self._state.value})"
        return response

    def _srv_step(self, request, response):
        if self._state is RunState.WAITING:
            missing = self._missing()
            if missing:
                response.success = False
                response.message = "not ready: waiting for " + ", ".join(missing)
                return response
            self._begin_run()
        if self._state is RunState.RUNNING:
            self._halt()
            self._state = RunState.PAUSED
            self.status.event("paused", step=self._published_through)
        if self._state is RunState.FINISHED:
            response.success, response.message = False, "run finished; call ~/reset first"
        elif not self.flow.may_publish():
            response.success, response.message = False, "flow control: consumers are behind"
        elif self._publish_frame():
            response.success = True
            response.message = f"published step {self._published_through}"
        else:
            response.success, response.message = False, "run finished"
        return response

    def _srv_reset(self, request, response):
        self._halt()
        self.sim.reset(self.sim.params, commands=list(self._script))
        self._state = RunState.WAITING
        self._start_requested = False
        self._waiting_for = None
        self._published_through = -1
        self.run_id = new_run_id()
        self.flow.add_run(self.run_id)
        self.status.event("reset", scripted_commands=len(self._script), next_run_id=self.run_id)
        self.status.run_id = self.run_id
        response.success = True
        response.message = "reset to step 0 (paused; call ~/start)"
        return response


def main(args: list[str] | None = None) -> int:
    return run_node(SimulatorNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
