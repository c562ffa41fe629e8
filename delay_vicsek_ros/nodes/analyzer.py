"""analyzer: live observables of the flock, computed with the offline functions.

Subscribes /flock/poses raw, decodes each frame with ``msg_tools.decode_pose_array`` and calls
``observables.mean_heading`` / ``polarization`` / ``curvature`` and ``analysis.RunningStats`` /
``relaxation_time`` — the same functions the offline bag analysis uses, so the published values
equal those computed from the recorded bag. Outputs are geometry_msgs/Vector3Stamped with
header.stamp = the frame's sim time (step = stamp / time_step):

* /analysis/order       (Φ̄x, Φ̄y, Φ): mean heading Φ̄ = (1/N) Σ h_i and polarization Φ = |Φ̄|.
* /analysis/curvature   (κ, ⟨κ⟩, Var κ): κ(t) = Φ̄(t_prev) × Φ̄(t) between consecutive frames
  (Eq. 16), and its running mean and (population) variance over frames at steps >= transient
  (NaN before).
* /analysis/response    (⟨κ⟩/σ, σ, α_MF) while a bias is on (σ = φ N_L / N learnt from
  /flock/commands), averaged over frames at steps >= transient since σ last changed;
  α_MF = 1/(1 + τ (N−1)/N) is the mean-field slope (theory.mean_field.curvature_mean / σ).
* /analysis/relaxation  (t_R − t_kick, t_kick, Φ(∞)) once per kick, ``relaxation_window`` steps
  after it: ``analysis.relaxation_time`` of Φ over [t_kick, t_kick + window] (steps).

Missed frames (a gap in the step sequence; step = stamp_ns / time_step_ns with time_step and
record_every from /flock/provenance, else from the parameters) are reported on /flock/status
("missed_frames", with the first and last missing step); a step going backwards is a "restart"
(simulator reset) and clears the statistics.
"""
from __future__ import annotations

import collections
import json
import math
import sys

import numpy as np
from rclpy.node import Node

import msg_tools

from .. import observables
from ..analysis import AnalysisError, RunningStats, relaxation_time
from ..engine import CommandError, LeaderControls
from . import common as C


class AnalyzerNode(C.QosMixin, Node):
    def __init__(self, *, node_name: str = "analyzer", qos_profiles=None, **kwargs):
        """``qos_profiles``: optional {kind: QoSProfile} replacing common.qos(kind)."""
        super().__init__(node_name, **kwargs)
        self._qos_profiles = dict(qos_profiles or {})
        from geometry_msgs.msg import PoseArray, Vector3Stamped
        from std_msgs.msg import String

        self.params = C.declare_sim_params(self)
        P = C.declare_node_param
        self.transient_param = P(self, "transient", -1, "κ statistics use frames at steps >= "
                                 "this; -1 = leader_start (t_I)", low=-1, high=10**12)
        self.relaxation_window = P(self, "relaxation_window", 200, "steps of Φ after a kick "
                                   "used for the relaxation time", low=2, high=10**9)
        self.relaxation_fraction = P(self, "relaxation_fraction", 0.99, "t_R: Φ reaches this "
                                     "fraction of Φ(∞) (Sec. IV)", low=1e-6, high=1.0)
        self.relaxation_measure = P(self, "relaxation_measure", "plateau", "'plateau' (the "
                                    "paper's Φ(t_R) = f Φ(∞)) or 'recovery' (f of the dip "
                                    "recovered); see analysis.relaxation_time")
        if self.relaxation_measure not in ("plateau", "recovery"):
            raise C.NodeError(f"parameter 'relaxation_measure' = {self.relaxation_measure!r} "
                              "must be one of 'plateau', 'recovery'")
        self.ack_every = P(self, "ack_every", 1, "send a flow-control ack every so many frames",
                           low=1, high=100000)
        self.queue_depth = P(self, "queue_depth", C.FRAME_DEPTH, "KEEP_LAST depth of the "
                             "/flock/poses subscription (>= the simulator's max_in_flight)",
                             low=1, high=100000)
        self.wait_for_subscribers = P(
            self, "wait_for_subscribers", 0, "say hello to the simulator (flow control) only "
            "once each /analysis/* publisher has this many matched subscriptions (1 in the demo: "
            "the recorder), so no output is published before it is recorded", low=0, high=1000)
        self.wait_for_script = P(
            self, "wait_for_script", False, "say hello to the simulator only once the leader "
            "script has arrived on /flock/commands, so σ and kicks are known before frame 0")
        self._script_seen = False
        self.frame_id = self.params.frame_id
        self.status = C.Status(self)
        mq = self._qos("metrics")
        self._pub_order = self.create_publisher(Vector3Stamped, C.ORDER, mq)
        self._pub_curv = self.create_publisher(Vector3Stamped, C.CURVATURE, mq)
        self._pub_resp = self.create_publisher(Vector3Stamped, C.RESPONSE, mq)
        self._pub_relax = self.create_publisher(Vector3Stamped, C.RELAXATION, mq)
        self.create_subscription(String, C.PROVENANCE, self._on_provenance, self._qos("latched"),
                                 raw=True)
        self.create_subscription(String, C.COMMANDS, self._on_commands, self._qos("events"),
                                 raw=True)
        self.create_subscription(String, C.STATUS, self._on_status, self._qos("events"), raw=True)
        self.create_subscription(PoseArray, C.POSES, self._on_frame,
                                 self._qos("frames", self.queue_depth), raw=True)
        self._configure(self.params.time_step_ns, self.params.record_every, self.params.delay,
                        self.params.leader_start)
        self._commands: list[tuple[int, int, object, str]] = []   # (step, seq, cmd, source)
        self._seq = 0
        self.frames = 0
        self.missed = 0
        self._reset_run()
        self.ack = C.FrameAck(self, self.ack_every, hello=self.wait_for_subscribers == 0)
        self.create_timer(0.05, self._housekeeping)

    def _housekeeping(self) -> None:
        if not self.ack.said_hello:
            pubs = (self._pub_order, self._pub_curv, self._pub_resp, self._pub_relax)
            if all(p.get_subscription_count() >= self.wait_for_subscribers for p in pubs) \
                    and (self._script_seen or not self.wait_for_script):
                self.ack.hello()
        self.ack.flush()

    # ------------------------------------------------------------------ configuration
    def _configure(self, time_step_ns: int, every: int, delay: int, leader_start: int) -> None:
        self.time_step_ns = int(time_step_ns)
        self.every = int(every)
        self.delay = int(delay)
        self.transient = leader_start if self.transient_param < 0 else self.transient_param

    def _reset_run(self) -> None:
        self.last_step = None
        self.prev_mean = None
        self.kappa_stats = RunningStats()
        self.resp_stats = RunningStats()
        self.controls = None
        self.sigma = 0.0
        self._due = 0                  # index into the sorted command list
        self._kick = None              # (kick step, steps [], phi [])
        self._phi_history = collections.deque(maxlen=self.relaxation_window + 1)
        self.last_values = {}

    def _on_provenance(self, data: bytes) -> None:
        try:
            prov = json.loads(msg_tools.decode_string(data))
            p = prov["params"]
            self._configure(int(prov["time_step_ns"]), int(p["record_every"]), int(p["delay"]),
                            int(p["leader_start"]))
        except (msg_tools.MsgError, ValueError, KeyError, TypeError) as exc:
            self.status.event("error", reason=f"unreadable {C.PROVENANCE}: {exc}")
            return
        if prov.get("params", {}).get("frame_id"):
            self.frame_id = prov["params"]["frame_id"]

    def _on_commands(self, data: bytes) -> None:
        try:
            source, cmds = C.parse_commands(msg_tools.decode_string(data))
        except (CommandError, msg_tools.MsgError):
            return   # the simulator reports bad commands
        if source == "script":
            self._script_seen = True
        for cmd in cmds:
            self._add_command(cmd, source)

    def _add_command(self, cmd, source: str) -> None:
        self._commands.append((cmd.step, self._seq, cmd, source))
        self._seq += 1
        done = self._commands[:self._due]
        rest = sorted(self._commands[self._due:], key=lambda c: (c[0], c[1]))
        self._commands = done + rest

    def _on_status(self, data: bytes) -> None:
        """The simulator re-targets a late command to the next step: follow it."""
        try:
            ev = json.loads(msg_tools.decode_string(data))
        except (msg_tools.MsgError, ValueError):
            return
        if ev.get("event") != "command_late" or ev.get("node") == self.get_name():
            return
        req = ev.get("command", {})
        for k in range(self._due, len(self._commands)):
            step, seq, cmd, source = self._commands[k]
            if (cmd.rule == req.get("rule") and cmd.angle == req.get("angle")
                    and step == req.get("step") and list(cmd.leaders) == req.get("leaders")):
                from ..engine import LeaderCommand
                moved = LeaderCommand(cmd.rule, cmd.angle, int(ev["applied_step"]), cmd.leaders)
                del self._commands[k]
                self._add_command(moved, source)
                return

    # ------------------------------------------------------------------ frames
    def _apply_commands(self, step: int, n: int) -> None:
        """Commands due by ``step`` update the leader controls -> σ; a kick starts a
        relaxation window."""
        if self.controls is None or len(self.controls.driven) != n:
            self.controls = LeaderControls(n)
        changed = False
        while self._due < len(self._commands) and self._commands[self._due][0] <= step:
            _, _, cmd, _ = self._commands[self._due]
            self._due += 1
            if any(not 0 <= i < n for i in cmd.leaders):
                continue
            self.controls.apply(cmd, np.zeros((n, 2)))
            changed = True
            if cmd.rule == "kick":   # frames since the kick's step seen already count too
                past = [(s, f) for s, f in self._phi_history if s >= cmd.step]
                self._kick = (cmd.step, [s for s, _ in past], [f for _, f in past])
        if changed:
            bias = ~self.controls.driven
            sigma = float(self.controls.rotation[bias].sum()) / n
            if sigma != self.sigma:
                self.sigma = sigma
                self.resp_stats = RunningStats()

    def _on_frame(self, data: bytes) -> None:
        try:
            frame = msg_tools.decode_pose_array(data)
        except msg_tools.MsgError as exc:
            self.status.event("frame_rejected", reason=str(exc))
            return
        stamp = frame.stamp_ns
        step, rem = divmod(stamp, self.time_step_ns)
        if rem:
            self.status.event("frame_rejected", stamp_ns=stamp,
                              reason=f"stamp is not a multiple of time_step_ns = "
                                     f"{self.time_step_ns}")
        if self.last_step is not None:
            expected = self.last_step + self.every
            if step <= self.last_step:                # backwards or repeated: a new run
                self.status.event("restart", step=step, previous_step=self.last_step)
                self._reset_run()
                self._due = 0
                self._commands = [c for c in self._commands if c[3] == "script"]
            elif step > expected:
                count = (step - expected + self.every - 1) // self.every
                self.missed += count
                self.status.event("missed_frames", count=count, first_missing=expected,
                                  last_missing=step - self.every, total=self.missed)
        heads = frame.headings
        n = heads.shape[0]
        self._apply_commands(step, n)
        mean = observables.mean_heading(heads)
        phi = float(observables.polarization(heads))
        self._publish(self._pub_order, (mean[0], mean[1], phi), stamp)
        consecutive = self.last_step is not None and step > self.last_step \
            and step - self.last_step == self.every and self.prev_mean is not None
        kappa = math.nan
        if consecutive:
            kappa = float(observables.curvature(np.stack([self.prev_mean, mean]))[0])
            if step >= self.transient:
                self.kappa_stats.update(kappa)
                if self.sigma != 0.0:
                    self.resp_stats.update(kappa)
        if not (self.last_step is not None and step == self.last_step):
            self.prev_mean = mean
            self.last_step = step
        if consecutive:
            self._publish(self._pub_curv, (kappa, self.kappa_stats.mean,
                                           self.kappa_stats.variance), stamp)
            if self.sigma != 0.0 and self.resp_stats.count:
                alpha_mf = 1.0 / (1.0 + self.delay * (n - 1) / n)
                self._publish(self._pub_resp, (self.resp_stats.mean / self.sigma, self.sigma,
                                               alpha_mf), stamp)
        self._relaxation(step, phi, stamp)
        self.last_values = {"step": step, "phi": phi, "kappa": kappa,
                            "kappa_mean": self.kappa_stats.mean,
                            "kappa_var": self.kappa_stats.variance, "sigma": self.sigma,
                            "response": (self.resp_stats.mean / self.sigma
                                         if self.sigma else math.nan)}
        self.frames += 1
        self.ack.frame(stamp)

    def _relaxation(self, step: int, phi: float, stamp: int) -> None:
        self._phi_history.append((step, phi))
        if self._kick is None:
            return
        t_kick, steps, phis = self._kick
        if step < t_kick:
            return
        steps.append(step)
        phis.append(phi)
        if step - t_kick >= self.relaxation_window:
            self._kick = None
            try:
                res = relaxation_time(np.asarray(phis), np.asarray(steps, dtype=np.float64),
                                      self.relaxation_fraction, measure=self.relaxation_measure)
            except AnalysisError as exc:    # e.g. Φ(∞) = 0: no relaxation time
                self.status.event("error", kick_step=t_kick, reason=str(exc))
                return
            self._publish(self._pub_relax, (res.time - t_kick, float(t_kick), res.plateau),
                          stamp)
            self.status.event("relaxation", kick_step=t_kick,
                              relaxation_steps=None if math.isnan(res.time)
                              else res.time - t_kick, plateau=res.plateau,
                              window=self.relaxation_window)

    def _publish(self, pub, xyz, stamp: int) -> None:
        pub.publish(msg_tools.encode_vector3_stamped(np.asarray(xyz, dtype=np.float64), stamp,
                                                     self.frame_id))

    # ------------------------------------------------------------------ end
    def shutdown(self, executor) -> None:
        """Make sure the subscribers (the recorder) have the last outputs before exiting."""
        from rclpy.duration import Duration

        self.ack.flush()
        v = self.last_values
        self.status.event("summary", frames=self.frames, missed=self.missed,
                          **{k: (None if isinstance(x, float) and math.isnan(x) else x)
                             for k, x in v.items()})
        import time

        t_end = time.monotonic() + 2.0     # at most 2 s in all
        for pub in (self._pub_order, self._pub_curv, self._pub_resp, self._pub_relax,
                    self.status.publisher):
            left = t_end - time.monotonic()
            if left <= 0:
                break
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))


def main(args: list[str] | None = None) -> int:
    return C.run_node(AnalyzerNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
