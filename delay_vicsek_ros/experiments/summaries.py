"""Per-run reduction: frames (step, positions, headings) in, a small dict of arrays out.

This is the *one* code path between raw runs and every analysis of the paper's figures: the
experiments feed it from the engine (``Simulation.iterate``) and ``delay-vicsek analyze`` feeds it
from a bag (:func:`bag_frames`), frame by frame, so that a bag and a batch run of the same seed
give the same numbers (``tests/test_offline.py``). It streams (O(N) memory per frame except where
a scenario needs the whole θ_i(t) table) and can be copied mid-run, which is how the biased runs of
Sec. VI branch off one shared transient (:meth:`RunSummarizer.copy`).

What is kept depends on the leader rule (paper section in brackets); all times are steps:

always            ``steps`` (T,), ``polarization`` Φ(t) (T,), ``mean_heading`` Φ̄(t) (T, 2)
                  (Φ = |Σ h_i|/N, README conventions). For ``bias`` runs only every
                  ``decimate``-th Φ is kept and Φ̄ only from t_I − 1 on (κ needs Φ̄(t−1)).
                  Optional (``keep_final``): ``final_positions``, ``final_headings`` (N, 2).
turn   [III]      ``leader_contacts`` (T,) followers within R of the leader; ``follower_angle``
                  (T,) heading angle of the followers' mean heading (unwrapped);
                  ``final_clusters`` (number of connected groups of followers, link < R),
                  ``final_largest`` (largest group / followers) and ``final_gyration`` (radius
                  of gyration of the followers, open space) and ``final_spread`` (std of
                  the followers' heading angles) at the last frame; optional
                  ``tracks`` (T, N, 2).
hold   [V]        ``distances`` d_i = |r_i(0) − r_L(0)| (N,) and ``offsets`` r_i(0) − r_L(0)
                  (N, 2); ``upper``/``lower`` half-plane masks
                  (N,) (relative to the leader at t_s, normal +y: the side the leader turns to for
                  φ > 0); θ_i, θ̇_i at ``snapshots`` steps after the turn (K, N); ``mean_rate``
                  ⟨θ̇⟩_N(t) (T−1,); ``signal_time`` T_i = argmax_t θ̇_i(t) (N,) from the raw rates
                  and ``signal_time_smooth`` from the Sec. V.B smoothing (sliding mean of 5, then
                  outliers beyond 5 |⟨θ̇_i⟩_t| over the whole run replaced), also
                  ``signal_time_mean5`` (the sliding mean alone); ``probe_rates`` (2, T−1) raw θ̇ of the two
                  particles nearest to r_L(0) + (0, 2) and r_L(0) + (0, 5) (Fig. 6 a-c).
bias   [VI]       ``kappa`` κ(t) = Φ̄(t−1) × Φ̄(t) for t ≥ t_I (Eq. 16) and its steps.

Rates are θ̇ = Δθ/Δstep, so a bag recorded every k steps gives per-step rates too (and T_i on a
k-step grid). Times in the hold/kick outputs are measured from the leader's start step t_s.
"""
from __future__ import annotations

import copy
import json
import math
import os
from typing import Any, Iterable, Iterator, NamedTuple

import numpy as np

from ..engine.geometry import min_image
from ..errors import UserError
from ..analysis import signal_times, smooth_rates
from ..params import SimParams, make_params

_TWO_PI = 2.0 * math.pi

__all__ = ["RunSummarizer", "summarize", "BagRun", "read_bag_run", "bag_frames",
           "LiveChange", "Segment", "run_segments", "PROBE_OFFSETS", "DEFAULT_SNAPSHOTS",
           "SummaryError"]

PROBE_OFFSETS = ((0.0, 2.0), (0.0, 5.0))      # Fig. 6 a-c: two particles, d ≈ 2 R and 5 R
DEFAULT_SNAPSHOTS = (1, 2, 3, 4, 5, 6, 8, 10, 15, 20, 30, 50)


class SummaryError(UserError):
    """Frames that cannot be summarised (wrong shape, no frame at the leader's start step...)."""


def _angles(headings: np.ndarray) -> np.ndarray:
    return np.arctan2(headings[:, 1], headings[:, 0])


def _components(positions: np.ndarray, radius: float, box: float | None) -> np.ndarray:
    """Connected components of the graph |r_i − r_j| < R; labels (n,)."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    if len(positions) == 0:
        return np.zeros(0, np.int64)
    tree = cKDTree(positions, boxsize=box)
    pairs = tree.query_pairs(radius * (1 - 1e-12), output_type="ndarray")
    n = len(positions)
    g = csr_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(g, directed=False)[1]


class RunSummarizer:
    """Streaming reduction of one run; feed frames in step order with :meth:`add`.

    Parameters
    ----------
    params : the run's resolved parameters (from the provenance of a bag, or the engine's).
    leaders : (N_L,) leader indices (``Simulation.leaders`` or the provenance's ``leaders``).
    snapshots : steps after t_s at which θ_i and θ̇_i are kept (hold runs).
    keep_tracks : keep all positions (turn runs; for the trajectory plot).
    decimate : keep every k-th Φ(t) of a bias run (its T = 3·10⁴ frames would dominate the cache).
    partial : the frames are a part of a run (a segment between live changes): when they lack
        what the leader rule's reduction needs (a hold segment after t_s), keep Φ(t) and the mean
        heading only and say why in ``not_analysed``, instead of raising SummaryError.
    keep_final : keep the last frame, ``final_positions`` and ``final_headings`` (N, 2) float32
        (any rule; a snapshot for a figure).
    """

    def __init__(self, params: SimParams, leaders: Iterable[int], *,
                 snapshots: Iterable[int] = DEFAULT_SNAPSHOTS, keep_tracks: bool = False,
                 decimate: int = 10, keep_final: bool = False, partial: bool = False):
        self.params = params
        self.partial = bool(partial)
        self.rule_error: str | None = None
        self.leaders = np.asarray(list(leaders), dtype=np.int64)
        self.rule = params.leader_rule
        self.start = int(params.leader_start)
        self.snapshots = tuple(int(s) for s in snapshots)
        self.keep_tracks = bool(keep_tracks)
        self.decimate = max(1, int(decimate))
        self.keep_final = bool(keep_final)
        self.box = params.box_length if params.periodic else None
        n = params.n_particles
        self.followers = np.setdiff1d(np.arange(n), self.leaders)
        self._ones = np.ones(n)
        self._steps: list[int] = []
        self._phi: list[float] = []
        self._phi_steps: list[int] = []
        self._mean: list[np.ndarray] = []
        self._mean_steps: list[int] = []
        self._contacts: list[int] = []
        self._follower_mean: list[np.ndarray] = []
        self._tracks: list[np.ndarray] = []
        self._dtheta: list[np.ndarray] = []
        self._snapset = set(self.snapshots)
        self._snap_theta: dict[int, np.ndarray] = {}
        self._raw = self._theta = None
        self._initial: np.ndarray | None = None
        self._last_pos: np.ndarray | None = None
        self._last_head: np.ndarray | None = None
        self._frames = 0

    def copy(self) -> "RunSummarizer":
        """An independent copy (lists copied; the stored per-frame arrays are never mutated)."""
        new = copy.copy(self)
        for name, value in vars(self).items():
            if isinstance(value, (list, dict)):
                setattr(new, name, type(value)(value))
        return new

    # ------------------------------------------------------------------ feeding
    def add(self, step: int, positions: np.ndarray, headings: np.ndarray) -> None:
        """One frame: r(t) (N, 2), h(t) (N, 2) unit vectors at step t (views are fine)."""
        n = self.params.n_particles
        if positions.shape != (n, 2) or headings.shape != (n, 2):
            raise SummaryError(f"frame at step {step} has positions {positions.shape} and headings "
                               f"{headings.shape}; expected ({n}, 2) for N = {n}")
        step = int(step)
        if self._steps and step <= self._steps[-1]:
            raise SummaryError(f"frames must come in increasing step order: step {step} after "
                               f"{self._steps[-1]}")
        self._steps.append(step)
        total = self._ones @ headings
        mean = total / n
        if self.rule != "bias" or self._frames % self.decimate == 0:
            self._phi.append(float(math.hypot(mean[0], mean[1])))
            self._phi_steps.append(step)
        if self.rule != "bias" or step >= self.start - 1:
            self._mean.append(mean)
            self._mean_steps.append(step)
        if self.rule == "turn":
            lead = int(self.leaders[0])
            d = positions - positions[lead]
            if self.box is not None:
                d = min_image(d, self.box)
            r2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]
            self._contacts.append(int(np.count_nonzero(r2 < self.params.radius ** 2)) - 1)
            self._follower_mean.append((total - headings[lead]) / max(n - 1, 1))
            if self.keep_tracks:
                self._tracks.append(np.array(positions, dtype=np.float64))
        elif self.rule == "hold":
            if step >= self.start:
                if self._initial is None:
                    if step != self.start:
                        self._rule_failed(f"hold run: no frame at the leader's start step "
                                          f"t_s = {self.start} (first frame after it: {step})")
                        self._frames += 1
                        return
                    self._initial = np.array(positions, dtype=np.float64)
                    self._raw = _angles(headings)
                    self._theta = self._raw.copy()
                else:
                    raw = _angles(headings)
                    d = raw - self._raw
                    d -= _TWO_PI * np.round(d / _TWO_PI)      # unwrap along time
                    self._raw = raw
                    self._theta = self._theta + d           # new array: copies stay intact
                    self._dtheta.append(d)
                if step - self.start in self._snapset:
                    self._snap_theta[step - self.start] = self._theta
        if self.rule == "turn" or self.keep_final:
            self._last_pos = np.array(positions, dtype=np.float64)
            self._last_head = np.array(headings, dtype=np.float64)
        self._frames += 1

    def _rule_failed(self, reason: str) -> None:
        """The leader rule's part cannot be reduced: SummaryError, or (``partial``) keep Φ(t)
        and the mean heading only from now on and say why."""
        if not self.partial:
            raise SummaryError(reason)
        self.rule = "none"
        self.rule_error = f"{self.params.leader_rule} analysis not possible in this segment: " \
                          f"{reason}"

    def feed(self, frames: Iterable[tuple[int, np.ndarray, np.ndarray]]) -> "RunSummarizer":
        for step, pos, head in frames:
            self.add(step, pos, head)
        return self

    # ------------------------------------------------------------------ result
    def result(self) -> dict[str, np.ndarray]:
        """The summary: a flat dict of numpy arrays (0-d for scalars), ready for ``np.savez``."""
        if not self._steps:
            raise SummaryError("no frame was added")
        p = self.params
        out: dict[str, np.ndarray] = {
            "steps": np.asarray(self._steps, np.int64),
            "phi_steps": np.asarray(self._phi_steps, np.int64),
            "polarization": np.asarray(self._phi, np.float64),
            "mean_steps": np.asarray(self._mean_steps, np.int64),
            "mean_heading": np.asarray(self._mean, np.float64).reshape(-1, 2),
            "leaders": self.leaders.copy(),
            "seed": np.asarray(p.seed, np.int64),
            "start": np.asarray(self.start, np.int64),
        }
        if self.rule_error is not None:
            out["not_analysed"] = self.rule_error
        if self.keep_final:
            out["final_positions"] = self._last_pos.astype(np.float32)
            out["final_headings"] = self._last_head.astype(np.float32)
        if self.rule == "turn":
            out["leader_contacts"] = np.asarray(self._contacts, np.int64)
            fm = np.asarray(self._follower_mean).reshape(-1, 2)
            out["follower_angle"] = np.unwrap(np.arctan2(fm[:, 1], fm[:, 0]))
            labels = _components(self._last_pos[self.followers], p.radius, self.box)
            counts = np.bincount(labels) if labels.size else np.zeros(1, np.int64)
            out["final_clusters"] = np.asarray(len(counts), np.int64)
            out["final_largest"] = np.asarray(counts.max() / max(len(self.followers), 1))
            fp = self._last_pos[self.followers]
            out["final_gyration"] = np.asarray(float(np.sqrt(np.mean(np.sum(
                (fp - fp.mean(axis=0)) ** 2, axis=1)))) if len(fp) else 0.0)
            fa = _angles(self._last_head[self.followers])
            out["final_spread"] = np.asarray(float(np.std(np.angle(np.exp(1j * (
                fa - np.angle(np.mean(np.exp(1j * fa)))))))) if len(fa) else 0.0)
            if self.keep_tracks:
                out["tracks"] = np.asarray(self._tracks)
        elif self.rule == "hold":
            try:
                out.update(self._hold_result())
            except SummaryError as exc:
                self._rule_failed(str(exc))
                out["not_analysed"] = self.rule_error
        elif self.rule == "bias":
            ms = out["mean_steps"]
            mh = out["mean_heading"]
            consecutive = np.diff(ms) > 0
            kappa = mh[:-1, 0] * mh[1:, 1] - mh[:-1, 1] * mh[1:, 0]
            keep = consecutive & (ms[1:] >= self.start)
            out["kappa"] = kappa[keep]
            out["kappa_steps"] = ms[1:][keep]
            out["kappa_spacing"] = np.asarray(int(np.max(np.diff(ms))) if len(ms) > 1 else 1)
            del out["mean_heading"], out["mean_steps"]   # κ is what is analysed; keep it small
        return out

    def _hold_result(self) -> dict[str, np.ndarray]:
        if self._initial is None or not self._dtheta:
            raise SummaryError("hold run: need frames at the leader's start step and after it")
        lead = int(self.leaders[0])
        steps = np.asarray(self._steps, np.int64)
        steps = steps[steps >= self.start] - self.start             # time since the turn
        dt = np.diff(steps).astype(np.float64)
        rates = np.asarray(self._dtheta) / dt[:, None]                # (T-1, N), row k: steps[k+1]
        off = self._initial - self._initial[lead]
        if self.box is not None:
            off -= self.box * np.round(off / self.box)
        dist = np.hypot(off[:, 0], off[:, 1])
        t_raw = signal_times(rates, first_step=0).astype(np.int64)
        t_mean5 = signal_times(smooth_rates(rates, 5, None), first_step=0).astype(np.int64)
        t_smooth = signal_times(smooth_rates(rates, 5, 5.0), first_step=0).astype(np.int64)
        snaps = np.asarray(sorted(s for s in self._snap_theta if s >= 1), np.int64)
        idx = np.searchsorted(steps, snaps)
        probes = np.array([int(np.argmin(np.hypot(off[:, 0] - px, off[:, 1] - py)))
                           for px, py in PROBE_OFFSETS], np.int64)
        return {
            "distances": dist,
            "offsets": off,
            "upper": off[:, 1] > 0,
            "lower": off[:, 1] < 0,
            "rate_steps": steps[1:],
            "mean_rate": rates.mean(axis=1),
            "signal_time": steps[1:][t_raw],
            "signal_time_smooth": steps[1:][t_smooth],
            "signal_time_mean5": steps[1:][t_mean5],
            "signal_peak": rates.max(axis=0),
            "snap_steps": snaps,
            "snap_angles": np.asarray([self._snap_theta[s] for s in snaps]).reshape(
                -1, len(dist)),
            "snap_rates": rates[idx - 1],
            "probe_index": probes,
            "probe_rates": rates[:, probes].T.copy(),
            "final_angle": self._theta.copy(),
        }


def summarize(params: SimParams, leaders: Iterable[int],
              frames: Iterable[tuple[int, np.ndarray, np.ndarray]], **options: Any
              ) -> dict[str, np.ndarray]:
    """Reduce a whole run: ``RunSummarizer(params, leaders, **options).feed(frames).result()``."""
    return RunSummarizer(params, leaders, **options).feed(frames).result()


# --------------------------------------------------------------------------- bags
class LiveChange(NamedTuple):
    """A parameter changed while the run went on, as the simulator recorded it on flock/status
    (event ``<key>_changed`` with the new value under ``key`` and ``from_step``: the first step
    h(t) the new value shapes, the update t − 1 → t)."""

    step: int
    key: str
    value: Any


class BagRun(NamedTuple):
    """A bag opened for analysis: parameters and leaders from its provenance, counts checked;
    ``changes``: the live parameter changes of the run, in step order."""

    path: str
    params: SimParams
    leaders: np.ndarray
    provenance: dict
    counts: dict
    changes: tuple = ()


class Segment(NamedTuple):
    """Steps ``first_step`` <= t < ``end_step`` (None: to the end of the run) of one run, with
    the parameters that held there; ``changes`` are the live changes that start it."""

    index: int
    first_step: int
    end_step: int | None
    params: SimParams
    changes: tuple


def _provenance_leaders(raw, params: SimParams) -> np.ndarray:
    """The provenance's leader indices, checked: distinct integers in [0, N) (no negative index
    that would silently mean a particle counted from the end), at least one for a leader rule."""
    n = params.n_particles
    if not isinstance(raw, list) or not all(isinstance(i, int) and not isinstance(i, bool)
                                            for i in raw):
        raise SummaryError(f"'leaders' = {raw!r:.80} must be a list of particle indices")
    bad = [i for i in raw if not 0 <= i < n]
    if bad:
        raise SummaryError(f"leader index {bad[0]} is out of range: valid range [0, {n - 1}] "
                           f"(n_particles = {n})")
    if len(set(raw)) != len(raw):
        raise SummaryError(f"'leaders' = {raw!r:.80} repeats a particle")
    if params.leader_rule != "none" and not raw:
        raise SummaryError(f"'leaders' is empty but leader_rule = {params.leader_rule!r}")
    return np.asarray(raw, np.int64)


def _first_difference(a: Any, b: Any, where: str = "") -> str | None:
    """The first key path at which the JSON values ``a`` and ``b`` differ (None: equal); a key
    that only ``b`` has is no difference (``b``: the end-of-run record, which may add some)."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in a:
            if key not in b:
                return f"{where}{key}"
            diff = _first_difference(a[key], b[key], f"{where}{key}.")
            if diff is not None:
                return diff
        return None
    if type(a) is not type(b) or a != b:
        return where.rstrip(".") or "(the whole record)"
    return None


def _lookup(obj: Any, path: str) -> Any:
    for key in path.split("."):
        obj = obj.get(key, "(missing)") if isinstance(obj, dict) else "(missing)"
    return obj


def _check_provenance_records(path, prov: dict, topic_texts: list[str]) -> None:
    """metadata.yaml's provenance must say what the CRC-checked /flock/provenance message of
    the same run inside the MCAP file says (every field that message has). SummaryError
    naming the first field that differs otherwise."""
    from ..batch import PROVENANCE_KEY, PROVENANCE_TOPIC

    records = []
    for text in topic_texts:
        try:
            rec = json.loads(text)
        except ValueError:
            continue
        if isinstance(rec, dict):
            records.append(rec)
    if not records:
        return
    rid = prov.get("run_id")
    same_run = [r for r in records if r.get("run_id") == rid] or records
    diffs = [_first_difference(r, prov) for r in same_run]
    if any(d is None for d in diffs):
        return
    key = diffs[0]
    raise SummaryError(
        f"bag '{path}': the provenance in metadata.yaml (custom_data '{PROVENANCE_KEY}') says "
        f"{key} = {json.dumps(_lookup(prov, key))[:60]}, the CRC-checked {PROVENANCE_TOPIC} "
        f"message in the MCAP file says {json.dumps(_lookup(same_run[0], key))[:60]}: one of "
        "the two records was altered; refusing to analyse the bag")


def _live_changes(path, reader, prov: dict, params: SimParams) -> tuple[LiveChange, ...]:
    """The live parameter changes the bag records: flock/status events ``<key>_changed`` (key
    a parameter that may change while a simulation runs) of the provenance's run, in step
    order; each value is checked by the schema (SummaryError for one it refuses)."""
    from ..nodes import interface
    from ..nodes.protocol import ProtocolError, parse_status
    from ..params import SCHEMA

    topic = "/" + interface.STATUS
    if topic not in reader.topics():
        return ()
    live = {f"{k}_changed": k for k, spec in SCHEMA.items() if spec.live}
    rid = prov.get("run_id")
    changes = []
    for msg in reader.messages(topic):
        try:
            event = parse_status(msg.data)
        except ProtocolError:
            continue
        key = live.get(event["event"])
        if key is None or (rid is not None and event.get("run_id") != rid):
            continue
        step, value = event.get("from_step"), event.get(key)
        if isinstance(step, bool) or not isinstance(step, int) or step < 0:
            raise SummaryError(f"bag '{path}': a {event['event']} event has from_step = "
                               f"{step!r:.40}; expected a step (an integer >= 0)")
        try:
            value = getattr(params.replace(**{key: value}), key)
        except (ValueError, TypeError) as exc:
            raise SummaryError(f"bag '{path}': the {event['event']} event for step {step}: "
                               f"{exc}") from None
        changes.append(LiveChange(step, key, value))
    return tuple(sorted(changes, key=lambda c: c.step))


def run_segments(run: BagRun) -> list[Segment]:
    """The run cut at its live changes into segments of constant parameters (one segment for a
    run without changes). A change to the value that already holds starts no segment; several
    changes at one step start one."""
    segments = [Segment(0, 0, None, run.params, ())]
    for change in run.changes:
        last = segments[-1]
        if getattr(last.params, change.key) == change.value:
            continue
        params = last.params.replace(**{change.key: change.value})
        if change.step <= last.first_step:      # at the same step: one segment
            segments[-1] = last._replace(params=params, changes=last.changes + (change,))
            continue
        segments[-1] = last._replace(end_step=change.step)
        segments.append(Segment(len(segments), change.step, None, params, (change,)))
    return segments


def read_bag_run(path: str | os.PathLike) -> BagRun:
    """Open a bag, check its message counts against metadata.yaml (``BagReader.check_counts``)
    and its custom_data against the MCAP file's copy (``BagReader.check_custom_data``), read the
    provenance JSON (metadata.yaml custom_data, else the /flock/provenance topic), check it
    against the CRC-checked /flock/provenance message in the MCAP file, and collect the run's
    live parameter changes (flock/status ``<key>_changed`` events).

    Raises ``msg_tools.BagError`` for an unreadable or inconsistent bag and :class:`SummaryError`
    for a bag without provenance or whose records of it disagree.
    """
    import msg_tools

    from ..batch import POSES_TOPIC, PROVENANCE_KEY, PROVENANCE_TOPIC

    reader = msg_tools.BagReader(path)
    counts = reader.check_counts()
    text = reader.custom_data.get(PROVENANCE_KEY)
    topic_texts = []
    if PROVENANCE_TOPIC in reader.topics():
        for msg in reader.messages(PROVENANCE_TOPIC):
            try:
                topic_texts.append(msg_tools.decode_string(msg.data))
            except msg_tools.MsgError:
                continue
    if text is None and topic_texts:
        text = topic_texts[0]
    if text is None:
        raise SummaryError(f"bag '{path}' has no provenance (metadata.yaml custom_data "
                           f"'{PROVENANCE_KEY}' or topic {PROVENANCE_TOPIC}): its parameters "
                           "are unknown")
    try:
        prov = json.loads(text)
        params = make_params(prov["params"])
        leaders = _provenance_leaders(prov.get("leaders", []), params)
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise SummaryError(f"bag '{path}': provenance is not usable: {exc}") from None
    _check_provenance_records(path, prov, topic_texts)
    reader.check_custom_data()
    if POSES_TOPIC not in counts:
        raise SummaryError(f"bag '{path}' has no {POSES_TOPIC} messages")
    changes = _live_changes(path, reader, prov, params)
    return BagRun(os.fspath(path), params, leaders, prov, counts, changes)


def bag_frames(run: BagRun) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
    """Stream (step, positions, headings) of a bag's /flock/poses in log-time order.

    step = header.stamp_ns / time_step_ns (sim time, README "Bags"); it must be an integer.
    """
    import msg_tools

    from ..batch import POSES_TOPIC

    dt = run.params.time_step_ns
    reader = msg_tools.BagReader(run.path)
    for msg in reader.messages(POSES_TOPIC):
        frame = msg_tools.decode_pose_array(msg.data)
        step, rem = divmod(frame.stamp_ns, dt)
        if rem:
            raise SummaryError(f"bag '{run.path}': stamp {frame.stamp_ns} ns is not a multiple "
                               f"of time_step = {dt} ns")
        yield int(step), frame.positions, frame.headings
