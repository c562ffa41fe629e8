"""One streaming analysis of a run, frame by frame: ``push(step, headings) -> StreamOutput``.

The live analyzer node, the demo's bag report (``nodes.demo_report.analyse_bag``) and any offline
reader call this one class, so Φ, κ, ⟨κ⟩, Var κ, ⟨κ⟩/σ, α_MF and the relaxation time after a
kick are computed one way everywhere. ROS-free: arrays in, numbers out.

Per frame at step t (headings h_i, shape (N, 2), unit vectors):

* Φ̄(t) = (1/N) Σ h_i (``observables.mean_heading``), Φ(t) = |Φ̄(t)| (``polarization``).
* κ(t) = Φ̄(t_prev) × Φ̄(t) (Eq. 16, ``observables.curvature``) when the previous frame is
  exactly ``record_every`` steps earlier, else NaN.
* ⟨κ⟩, Var κ: running mean and population variance (``analysis.RunningStats``) of κ at steps
  >= ``transient``.
* σ = Σ_{biased} b_i / N from the applied leader commands — b_i the ``rotation`` control of
  the particles the rules leave free (not ``driven``), which the dynamics add after the update
  (Eq. 15; the DynamicsPart contract), whatever rule set it (:meth:`apply`: what the simulator
  reports in its ``command_applied`` events); ⟨κ⟩/σ over frames since σ last changed (while
  σ ≠ 0) and the mean-field slope α_MF = ⟨κ⟩_MF/σ = 1/(1 + τ (N−1)/N)
  (``theory.mean_field.curvature_mean``).
* after a kick at step t_k (a command of a rule registered with ``impulse=True``: kick, each
  pulse of pulse), once a frame at step >= t_k + ``relaxation_window`` arrives: the
  relaxation time t_R of Φ over [t_k, t_k + window] (``analysis.relaxation_time``).

A live parameter change from step s (:meth:`new_segment`) starts a segment: ⟨κ⟩, Var κ and
⟨κ⟩/σ restart with the first κ whose two frames are both at steps >= s, so no statistic pools
across the change (``delay-vicsek analyze`` cuts a recorded run the same way).

A step that does not advance (``step <= last step``) starts a new run (``restart``): the
statistics and the applied commands are cleared. A gap (step > last + record_every) is reported
as missed frames. Frames with non-finite or no headings raise :class:`StreamError` and change
nothing.
"""
from __future__ import annotations

import collections
import math
from typing import NamedTuple

import numpy as np

from .. import observables
from ..engine import LeaderCommand, LeaderControls
from ..engine.parts import RULES
from ._checks import AnalysisError
from .timeseries import CrossingTime, RunningStats, relaxation_time

__all__ = ["StreamAnalysis", "StreamOutput", "Relaxation", "StreamError", "alpha_mean_field"]


class StreamError(AnalysisError):
    """A frame the stream analysis cannot take (the message says why)."""


class Relaxation(NamedTuple):
    kick_step: int
    result: CrossingTime | None     # None if no relaxation time exists (e.g. Φ(∞) = 0)
    reason: str                     # why not, when result is None
    window: int


class StreamOutput(NamedTuple):
    step: int
    mean_heading: np.ndarray        # (2,) Φ̄
    polarization: float             # Φ
    kappa: float                    # κ (NaN without the previous frame)
    kappa_mean: float               # running ⟨κ⟩ (NaN before the first κ after the transient)
    kappa_var: float                # running Var κ
    sigma: float                    # σ (0 without bias)
    response: float                 # ⟨κ⟩/σ since σ last changed (NaN while σ = 0 or no κ yet)
    alpha_mean_field: float         # α_MF = 1/(1 + τ (N−1)/N)
    restart: int | None             # previous last step, if this frame starts a new run
    missed: tuple[int, int, int] | None   # (count, first missing step, last missing step)
    relaxation: Relaxation | None   # a relaxation window completed at this frame


def alpha_mean_field(n_particles: int, delay: int) -> float:
    """α_MF = ⟨κ⟩/σ of the mean-field model, 1/(1 + τ (N−1)/N) (theory.mean_field)."""
    from ..theory.mean_field import curvature_mean

    return n_particles * curvature_mean(n_particles, delay, 1.0)


class StreamAnalysis:
    def __init__(self, *, delay: int, record_every: int = 1, transient: int = 0,
                 relaxation_window: int = 200, relaxation_fraction: float = 0.99,
                 relaxation_measure: str = "plateau"):
        for name, value, low in (("delay", delay, 0), ("record_every", record_every, 1),
                                 ("relaxation_window", relaxation_window, 2)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise StreamError(f"{name} = {value!r} must be an integer >= {low}")
        if not 0.0 < relaxation_fraction <= 1.0:
            raise StreamError(f"relaxation_fraction = {relaxation_fraction!r} must be in (0, 1]")
        if relaxation_measure not in ("plateau", "recovery"):
            raise StreamError(f"relaxation_measure = {relaxation_measure!r} must be one of "
                              "'plateau', 'recovery'")
        self.delay = int(delay)
        self.record_every = int(record_every)
        self.transient = int(transient)
        self.relaxation_window = int(relaxation_window)
        self.relaxation_fraction = float(relaxation_fraction)
        self.relaxation_measure = relaxation_measure
        self.frames = 0
        self.missed_total = 0
        self._alpha = (-1, math.nan)      # (N, α_MF(N, τ)) of the latest frame
        self._pending: list[LeaderCommand] = []
        self.reset()

    def reset(self) -> None:
        """Forget the run (statistics, applied commands, kick windows)."""
        self.last_step: int | None = None
        self.prev_mean: np.ndarray | None = None
        self.kappa_stats = RunningStats()
        self.response_stats = RunningStats()
        self.controls: LeaderControls | None = None
        self.sigma = 0.0
        self._pending = []
        self._kick = None
        self._phi_history: collections.deque = collections.deque(
            maxlen=self.relaxation_window + 1)
        self.last: StreamOutput | None = None
        self.segment_start = 0              # the step the current segment starts at
        self._next_segment: int | None = None

    def new_segment(self, step: int) -> bool:
        """A live parameter change takes effect from ``step``: the κ statistics restart there
        (κ at steps t with t - record_every >= ``step``). Returns False when frames at steps >=
        ``step`` were analysed already: the statistics restart at once, and those frames'
        κ are in neither segment."""
        step = int(step)
        if self.last_step is None or step > self.last_step:
            self._next_segment = step
            return True
        self._start_segment(step)
        return False

    def _start_segment(self, step: int) -> None:
        self.segment_start = step
        self._next_segment = None
        self.kappa_stats = RunningStats()
        self.response_stats = RunningStats()

    # ------------------------------------------------------------------ commands
    @property
    def pending(self) -> tuple[LeaderCommand, ...]:
        """Applied commands whose step no frame has reached yet."""
        return tuple(self._pending)

    def apply(self, command: LeaderCommand, step: int | None = None) -> None:
        """A leader command the simulator applied at ``step`` (default: ``command.step``); it
        takes effect with the frame at that step (or at once, if that frame is already in)."""
        if step is not None and step != command.step:
            command = LeaderCommand(command.rule, command.angle, int(step), command.leaders)
        self._pending.append(command)
        self._pending.sort(key=lambda c: c.step)
        if self.last_step is not None and command.step <= self.last_step and self.controls:
            self._apply_due(self.last_step, len(self.controls.driven))

    def _apply_due(self, step: int, n: int) -> None:
        if self.controls is None or len(self.controls.driven) != n:
            self.controls = LeaderControls(n)
        changed = False
        while self._pending and self._pending[0].step <= step:
            cmd = self._pending.pop(0)
            if any(not 0 <= i < n for i in cmd.leaders):
                continue
            self.controls.apply(cmd, np.zeros((n, 2)))
            changed = True
            if RULES[cmd.rule].impulse:   # a kick (or a pulse): Φ relaxes after it; frames
                # since the command's step seen already count too
                past = [(s, f) for s, f in self._phi_history if s >= cmd.step]
                self._kick = (cmd.step, [s for s, _ in past], [f for _, f in past])
        if changed:
            bias = ~self.controls.driven
            sigma = float(self.controls.rotation[bias].sum()) / n
            if sigma != self.sigma:
                self.sigma = sigma
                self.response_stats = RunningStats()

    # ------------------------------------------------------------------ frames
    def push(self, step: int, headings: np.ndarray) -> StreamOutput:
        heads = np.asarray(headings, dtype=np.float64)
        if heads.ndim != 2 or heads.shape[1] != 2 or heads.shape[0] == 0:
            raise StreamError(f"headings must have shape (N >= 1, 2), got {heads.shape}")
        return self.push_mean(step, observables.mean_heading(heads), heads.shape[0])

    def push_mean(self, step: int, mean: np.ndarray, n: int) -> StreamOutput:
        """:meth:`push` of a frame given by its mean heading Φ̄ (the (2,) array
        ``observables.mean_heading`` gives) and its particle count ``n``: every output of the
        stream depends on the headings only through Φ̄ (the live analyzer computes it straight
        from the frame's bytes, ``msg_tools.pose_array_mean_heading``)."""
        if not (math.isfinite(mean[0]) and math.isfinite(mean[1])):
            # (a NaN or an infinity anywhere makes the mean non-finite)
            raise StreamError("headings hold non-finite values")
        if n < 1:
            raise StreamError(f"a frame needs N >= 1 particles, got {n}")
        step = int(step)
        n = int(n)
        restart = missed = None
        if self.last_step is not None:
            expected = self.last_step + self.record_every
            if step <= self.last_step:                # backwards or repeated: a new run
                restart = self.last_step
                pending = self._pending
                self.reset()
                self._pending = [c for c in pending if c.step >= step]
            elif step > expected:
                count = (step - expected + self.record_every - 1) // self.record_every
                self.missed_total += count
                missed = (count, expected, step - self.record_every)
        self._apply_due(step, n)
        if self._next_segment is not None and step >= self._next_segment:
            self._start_segment(self._next_segment)
        phi = float(np.hypot(mean[0], mean[1]))       # observables.polarization(heads)
        consecutive = (self.last_step is not None and self.prev_mean is not None
                       and step - self.last_step == self.record_every)
        kappa = math.nan
        if consecutive:
            kappa = float(observables.curvature(np.stack([self.prev_mean, mean]))[0])
            if step >= self.transient and self.last_step >= self.segment_start:
                self.kappa_stats.update(kappa)
                if self.sigma != 0.0:
                    self.response_stats.update(kappa)
        self.prev_mean = mean
        self.last_step = step
        relax = self._relaxation(step, phi)
        response = (self.response_stats.mean / self.sigma
                    if self.sigma != 0.0 and self.response_stats.count else math.nan)
        self.frames += 1
        if self._alpha[0] != n:
            self._alpha = (n, alpha_mean_field(n, self.delay))
        self.last = StreamOutput(step, mean, phi, kappa, self.kappa_stats.mean,
                                 self.kappa_stats.variance, self.sigma, response,
                                 self._alpha[1], restart, missed, relax)
        return self.last

    def _relaxation(self, step: int, phi: float) -> Relaxation | None:
        self._phi_history.append((step, phi))
        if self._kick is None:
            return None
        t_kick, steps, phis = self._kick
        if step < t_kick:
            return None
        steps.append(step)
        phis.append(phi)
        if step - t_kick < self.relaxation_window:
            return None
        self._kick = None
        try:
            res = relaxation_time(np.asarray(phis), np.asarray(steps, dtype=np.float64),
                                  self.relaxation_fraction, measure=self.relaxation_measure)
        except AnalysisError as exc:    # e.g. Φ(∞) = 0: no relaxation time
            return Relaxation(t_kick, None, str(exc), self.relaxation_window)
        return Relaxation(t_kick, res, "", self.relaxation_window)
