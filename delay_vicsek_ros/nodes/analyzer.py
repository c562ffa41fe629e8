"""analyzer: live observables of the flock, from the one streaming analysis.

Subscribes flock/poses raw, takes each frame's mean heading straight from its bytes
(``msg_tools.pose_array_mean_heading``: the same value, bit for bit, as decoding the frame and
averaging its headings) and pushes it into ``analysis.stream.StreamAnalysis`` — the class the
demo's bag report uses too, so the
published values equal those computed from the recorded bag. σ and the kicks are learnt from
the simulator's ``command_applied`` events on flock/status (validated with the engine's
``LeaderCommand.validate``, as the simulator validates them), never re-derived.

Outputs (topic names relative to the node's namespace; see docs/ros-interface.md):

* std_msgs/Float64, one quantity per topic, published while they have subscribers:
  analysis/polarization Φ, analysis/kappa κ, analysis/kappa_mean ⟨κ⟩, analysis/kappa_var
  Var κ, analysis/response ⟨κ⟩/σ, analysis/sigma σ, analysis/alpha_mean_field α_MF,
  analysis/relaxation_time t_R − t_kick.
* geometry_msgs/Vector3Stamped with header.stamp = the frame's sim time (std_msgs/Float64 has
  no header; these tie each value to its frame, which the recorder and the offline comparison
  need): analysis/stamped/order (Φ̄x, Φ̄y, Φ), analysis/stamped/curvature (κ, ⟨κ⟩, Var κ),
  analysis/stamped/response (⟨κ⟩/σ, σ, α_MF), analysis/stamped/relaxation
  (t_R − t_kick, t_kick, Φ(∞)).

The node is bound to one simulator for its whole life (:mod:`.identity`): its first announced
provenance binds the run (later runs of that simulator after a ``reset`` are followed); a frame,
provenance or announcement of anything else is a ``conflict`` — counted, reported, never
analysed, never acknowledged, never a reason to restart. With conflicts the node exits with
status 3 and one line naming them.

A live parameter change of the bound run (``noise_changed`` on flock/status) starts a segment:
⟨κ⟩, Var κ and ⟨κ⟩/σ restart at its ``from_step`` (``StreamAnalysis.new_segment``; the cut
``delay-vicsek analyze`` makes in the bag), announced as ``segment_started`` and listed in the
closing ``summary``.

Missed frames, restarts, malformed frames and messages are reported on flock/status; the node
keeps running whatever arrives.
"""
from __future__ import annotations

import math
import sys
from functools import partial

import numpy as np

import msg_tools

from ..analysis.stream import StreamAnalysis, StreamError
from ..engine import CommandError
from ..engine.schema import SCHEMA
from . import interface
from .base import FlockNode
from .events import FrameAck, Status
from .identity import CONFLICT_STATUS, Foreign, RunBinding
from .parameters import declare_node_param, declare_sim_params
from .protocol import ProtocolError, parse_commands, parse_provenance, parse_status
from .runtime import run_node, wait_delivered

#: the flock/status events of a live parameter change -> the parameter
LIVE_CHANGES = {f"{k}_changed": k for k, spec in SCHEMA.items() if spec.live}


class AnalyzerNode(FlockNode):
    def __init__(self, *, node_name: str = "analyzer", qos_profiles=None, **kwargs):
        """``qos_profiles``: optional {kind: QoSProfile} replacing interface.qos(kind)."""
        super().__init__(node_name, qos_profiles=qos_profiles, **kwargs)
        from geometry_msgs.msg import PoseArray, Vector3Stamped
        from std_msgs.msg import Float64, String

        self._Float64 = Float64
        self.params = declare_sim_params(self)
        param = declare_node_param
        self.transient_param = param(self, "transient", -1, "κ statistics use frames at steps >= "
                                     "this; -1 = leader_start (t_I)", low=-1, high=10**12)
        self.relaxation_window = param(self, "relaxation_window", 200, "steps of Φ after a kick "
                                       "used for the relaxation time", low=2, high=10**9)
        self.relaxation_fraction = param(self, "relaxation_fraction", 0.99, "t_R: Φ reaches this "
                                         "fraction of Φ(∞) (Sec. IV)", low=1e-6, high=1.0)
        self.relaxation_measure = param(self, "relaxation_measure", "plateau", "'plateau' (the "
                                        "paper's Φ(t_R) = f Φ(∞)) or 'recovery' (f of the dip "
                                        "recovered); see analysis.relaxation_time")
        if self.relaxation_measure not in ("plateau", "recovery"):
            raise interface.NodeError(
                f"parameter 'relaxation_measure' = {self.relaxation_measure!r} "
                "must be one of 'plateau', 'recovery'")
        self.ack_every = param(self, "ack_every", interface.ACK_EVERY,
                               "send a flow-control ack every so many frames", low=1, high=100000)
        self.queue_depth = param(self, "queue_depth", interface.FRAME_DEPTH, "KEEP_LAST depth "
                                 "of the flock/poses subscription (>= the simulator's "
                                 "max_in_flight)",
                                 low=1, high=100000)
        self.wait_for_subscribers = param(
            self, "wait_for_subscribers", 0, "say hello to the simulator (flow control) only "
            "once each analysis/stamped/* publisher has this many matched subscriptions (1 in "
            "the demo: the recorder), so no output is published before it is recorded",
            low=0, high=1000)
        self.frame_id = self.params.frame_id
        self.run_id = ""
        self.exit_status = 0
        self.status = Status(self)
        self.binding = RunBinding(self, self.status, follow=True)
        p0 = self.params                # (frames before the provenance: the declared scenario)
        self.binding.expect(p0.n_particles, p0.frame_id, p0.time_step_ns, p0.record_every,
                            p0.steps)
        from rclpy.event_handler import SubscriptionEventCallbacks
        mq = self._qos("metrics")
        self._stamped = {t: self.create_publisher(Vector3Stamped, t, mq)
                         for t in (interface.ORDER, interface.CURVATURE,
                                   interface.RESPONSE_STAMPED, interface.RELAXATION)}
        self._live = {t: self.create_publisher(Float64, t, mq) for t in interface.LIVE_ANALYSIS}
        self._live_on: set[str] = set()
        def writers(topic):
            return SubscriptionEventCallbacks(matched=partial(
                self.binding.matched, self.resolve_topic_name(topic),
                frames=topic == interface.POSES))
        self.create_subscription(String, interface.PROVENANCE, self._on_provenance,
                                 self._qos("latched"), raw=True,
                                 event_callbacks=writers(interface.PROVENANCE))
        # (deeper than the default: σ and the kicks arrive among every node's events, and a
        # keep-last queue drops the oldest when a burst of other events outruns this node)
        self.create_subscription(String, interface.STATUS, self._on_status,
                                 self._qos("events", 10 * interface.EVENT_DEPTH), raw=True)
        self.create_subscription(PoseArray, interface.POSES, self._on_frame,
                                 self._qos("frames", self.queue_depth), raw=True,
                                 event_callbacks=writers(interface.POSES))
        self.time_step_ns = self.params.time_step_ns
        self.stream = self._stream(self.params.record_every, self.params.delay,
                                   self.params.leader_start)
        self.frames = 0
        self.segments = self._first_segment(vars(self.params))
        self.ack = FrameAck(self, self.ack_every, hello=self.wait_for_subscribers == 0)
        self.steady_timer(0.05, self._housekeeping)

    def _housekeeping(self) -> None:
        if not self.ack.said_hello:
            if all(p.get_subscription_count() >= self.wait_for_subscribers
                   for p in self._stamped.values()):
                self.ack.hello()
        self.ack.flush()
        self._live_on = {t for t, p in self._live.items() if p.get_subscription_count()}

    # ------------------------------------------------------------------ configuration
    def _stream(self, every: int, delay: int, leader_start: int) -> StreamAnalysis:
        """The streaming analysis of a run (StreamError for settings it refuses)."""
        transient = leader_start if self.transient_param < 0 else self.transient_param
        return StreamAnalysis(delay=int(delay), record_every=int(every),
                              transient=int(transient),
                              relaxation_window=self.relaxation_window,
                              relaxation_fraction=self.relaxation_fraction,
                              relaxation_measure=self.relaxation_measure)

    def _reject(self, topic: str, exc: Exception) -> None:
        self.status.event("message_rejected", topic=topic, reason=str(exc))

    def _on_provenance(self, data: bytes) -> None:
        """The provenance of the bound run (or of its simulator's next run after a reset): its
        parameters and run id. A provenance of any other run is a conflict."""
        try:
            prov = parse_provenance(data)
            p = prov["params"]
            rid = prov.get("run_id", "")
            stream = self._stream(p["record_every"], p["delay"], p["leader_start"])
            decision = self.binding.provenance(rid, data)
        except (ProtocolError, StreamError) as exc:
            self._reject(interface.PROVENANCE, exc)
            return
        except Foreign as exc:
            self.binding.conflict("provenance", str(exc), run_id_seen=str(rid)[:40])
            return
        if decision == "pending":
            self.status.event("ignored", topic=interface.PROVENANCE, run_id_seen=rid,
                              reason="no simulator announced this run id on flock/status")
            return
        if decision == "same":
            return
        old, self.stream = self.stream, stream
        self.time_step_ns = prov["time_step_ns"]
        # (frame_id and n_particles were checked by parse_provenance: a PoseArray carries them)
        self.binding.expect(p["n_particles"], p.get("frame_id", self.frame_id),
                            prov["time_step_ns"], p["record_every"],
                            p.get("steps", self.params.steps))
        if old.last_step is None:
            # command_applied events of this run that came in before its provenance
            for cmd in old.pending:
                self.stream.apply(cmd)
        self.frame_id = p.get("frame_id", self.frame_id)
        self.segments = self._first_segment(p)
        self.run_id = rid
        self.status.run_id = self.ack.run_id = self.run_id
        self.n_particles = p["n_particles"]

    def _on_status(self, data: bytes) -> None:
        """The simulators' announcements (the run binding) and ``command_applied`` events of
        the bound run: σ and kicks."""
        try:
            ev = parse_status(data)
        except ProtocolError as exc:
            self._reject(interface.STATUS, exc)
            return
        pending = self.binding.on_status(ev)
        if pending is not None:
            self._on_provenance(pending)        # its run is announced now
        if ev["node"] == self.get_name() or ev["event"] not in ("command_applied",
                                                                 *LIVE_CHANGES):
            return
        if self.binding.run_id is not None and ev.get("run_id") != self.binding.run_id:
            return      # an event of another run
        if ev["event"] in LIVE_CHANGES:
            self._on_live_change(ev)
            return
        try:
            _, (cmd,) = parse_commands(_json_text(ev.get("command")))
            step = ev.get("applied_step")
            if isinstance(step, bool) or not isinstance(step, int) or step < 0:
                raise CommandError(f"'applied_step' must be an integer >= 0, got {step!r:.40}")
            cmd.validate(getattr(self, "n_particles", self.params.n_particles))
        except (CommandError, ValueError) as exc:
            self._reject(interface.STATUS, exc)
            return
        late = self.stream.last_step is not None and step <= self.stream.last_step
        self.stream.apply(cmd, step)
        if late:
            self.status.event("command_event_late", applied_step=step,
                              last_step=self.stream.last_step,
                              reason="the frame of the command's step was analysed before the "
                                     "event arrived; it counts from the next frame")

    @staticmethod
    def _first_segment(params: dict) -> list[dict]:
        """The segments of a run that has just started: one, from step 0, with the live
        parameters' values of its provenance (or of the declared scenario)."""
        return [{"from_step": 0, **{k: params.get(k) for k in LIVE_CHANGES.values()}}]

    def _on_live_change(self, ev: dict) -> None:
        """``<key>_changed`` of the bound run: a segment of the new value starts at its
        ``from_step`` (the κ statistics restart there, as ``analyze`` cuts the bag)."""
        key = LIVE_CHANGES[ev["event"]]
        step, value = ev.get("from_step"), ev.get(key)
        try:
            if isinstance(step, bool) or not isinstance(step, int) or step < 0:
                raise ValueError(f"'from_step' must be an integer >= 0, got {step!r:.40}")
            value = getattr(self.params.replace(**{key: value}), key)
        except (ValueError, TypeError) as exc:
            self._reject(interface.STATUS, exc)
            return
        if self.segments[-1][key] == value:
            return                  # the value that holds already: no new segment
        in_time = self.stream.new_segment(step)
        self.segments.append({**self.segments[-1], "from_step": step, key: value})
        self.status.event("segment_started", from_step=step, **{key: value},
                          segment=len(self.segments) - 1,
                          **({} if in_time else {"late": True, "reason": (
                              "frames after the change were analysed before its event "
                              "arrived; their κ are in neither segment")}))

    # ------------------------------------------------------------------ frames
    def _on_frame(self, data: bytes) -> None:
        prof = self.prof
        prof.start()
        try:
            stamp = self.binding.frame(data)
        except Foreign as exc:
            self.binding.conflict("frame", str(exc))
            return                   # not the run's: not analysed, not acknowledged
        prof.mark("identity")
        try:
            _, n, mean = msg_tools.pose_array_mean_heading(data)
            prof.mark("decode")
            step, rem = divmod(stamp, self.time_step_ns)
            if rem or stamp < 0:
                raise StreamError(f"stamp {stamp} ns is not a non-negative multiple of "
                                  f"time_step_ns = {self.time_step_ns}")
            out = self.stream.push_mean(step, mean, n)
            prof.mark("analysis")
        except (msg_tools.MsgError, StreamError) as exc:
            # (laid out as the run's frame, but not one a simulator sends: not acknowledged)
            self.binding.undo_frame()
            self.status.event("frame_rejected", reason=str(exc))
            return
        try:
            self._publish(out, stamp)
        except (msg_tools.MsgError, ValueError, OverflowError) as exc:
            self.status.event("error", step=step, reason=f"outputs not published: {exc}")
        prof.mark("publish_outputs")
        self.frames += 1
        self.ack.frame(stamp)
        prof.mark("acks")
        prof.frame()

    def _publish(self, out, stamp: int) -> None:
        step = out.step
        if out.restart is not None:
            self.status.event("restart", step=step, previous_step=out.restart)
        if out.missed is not None:
            count, first, last = out.missed
            self.status.event("missed_frames", count=count, first_missing=first,
                              last_missing=last, total=self.stream.missed_total)
        # x, y, z as interface.STAMPED_FIELDS names them
        self._vec(interface.ORDER, (out.mean_heading[0], out.mean_heading[1], out.polarization),
                  stamp)
        live = self._live_on
        if not math.isnan(out.kappa):
            self._vec(interface.CURVATURE, (out.kappa, out.kappa_mean, out.kappa_var), stamp)
            if out.sigma != 0.0 and not math.isnan(out.response):
                self._vec(interface.RESPONSE_STAMPED,
                          (out.response, out.sigma, out.alpha_mean_field), stamp)
        if live:
            for topic, value in ((interface.POLARIZATION, out.polarization),
                                 (interface.KAPPA, out.kappa),
                                 (interface.KAPPA_MEAN, out.kappa_mean),
                                 (interface.KAPPA_VAR, out.kappa_var),
                                 (interface.RESPONSE, out.response), (interface.SIGMA, out.sigma),
                                 (interface.ALPHA_MEAN_FIELD, out.alpha_mean_field)):
                if topic in live:
                    self._live[topic].publish(self._Float64(data=float(value)))
        if out.relaxation is not None:
            self._relaxation(out.relaxation, stamp)

    def _relaxation(self, r, stamp: int) -> None:
        if r.result is None:
            self.status.event("error", kick_step=r.kick_step, reason=r.reason)
            return
        res = r.result
        self._vec(interface.RELAXATION,
                  (res.time - r.kick_step, float(r.kick_step), res.plateau), stamp)
        if interface.RELAXATION_TIME in self._live_on:
            self._live[interface.RELAXATION_TIME].publish(
                self._Float64(data=res.time - r.kick_step))
        self.status.event("relaxation", kick_step=r.kick_step,
                          relaxation_steps=None if math.isnan(res.time)
                          else res.time - r.kick_step, plateau=res.plateau, window=r.window)

    def _vec(self, topic: str, xyz, stamp: int) -> None:
        self._stamped[topic].publish(msg_tools.encode_vector3_stamped(
            np.asarray(xyz, dtype=np.float64), stamp, self.frame_id))

    # ------------------------------------------------------------------ end
    def last_values(self) -> dict:
        o = self.stream.last
        if o is None:
            return {}
        return {"step": o.step, "phi": o.polarization, "kappa": o.kappa,
                "kappa_mean": o.kappa_mean, "kappa_var": o.kappa_var, "sigma": o.sigma,
                "response": o.response}

    def shutdown(self, executor) -> None:
        """Make sure the subscribers (the recorder) have the last outputs before exiting."""
        self.ack.flush()
        line = self.binding.summary()
        if line is not None:
            self.exit_status = CONFLICT_STATUS
            print(line, file=sys.stderr, flush=True)
        self.status.event("summary", frames=self.frames, missed=self.stream.missed_total,
                          warnings=self.status.warnings(),
                          conflicts=dict(sorted(self.binding.conflicts.items())),
                          runs=self.binding.runs, segments=self.segments,
                          **{k: (None if isinstance(x, float) and math.isnan(x) else x)
                             for k, x in self.last_values().items()})
        wait_delivered((*self._stamped.values(), self.status.publisher), 2.0)


def _json_text(obj) -> str:
    import json

    return json.dumps(obj)


def main(args: list[str] | None = None) -> int:
    return run_node(AnalyzerNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
