"""The report of ``delay-vicsek demo`` on its recorded bag: :func:`analyse_bag` reads the bag
with msg_tools and pushes its frames through ``analysis.stream.StreamAnalysis`` (the analyzer
node's own class); :func:`print_analysis` prints Φ(t), ⟨κ⟩, Var κ and ⟨κ⟩/σ against the
mean-field slope. The PNG of the same result is ``report.plot_analysis``.

This module imports no rclpy: the bag is read with msg_tools.
"""
from __future__ import annotations

__all__ = ["analyse_bag", "print_analysis"]


def _bag_topic(name: str) -> str:
    return "/" + name      # the recorder stores names relative to its namespace


def analyse_bag(path: str, params) -> dict:
    """Offline analysis of a recorded bag: its frames pushed through
    ``analysis.stream.StreamAnalysis`` (the analyzer node's class) with the scenario's leader
    commands (as the simulator applies them), plus batch-means error bars.

    A live parameter change recorded in the bag (``<key>_changed`` on flock/status) ends the
    scenario's parameters: the κ statistics cover the frames before the first change only
    (``segments`` lists them all; ``delay-vicsek analyze`` analyses each), and the analyzer's
    live values, which are the last segment's, are not reported.

    Returns a dict: steps (T,), phi (T,), kappa (T-1,) (kappa[k] at steps[k+1]), the κ
    statistics after t_I, σ, ⟨κ⟩/σ, the mean-field slopes, the message counts, the frames
    missing from the step sequence, the segments of constant parameters, and the analyzer's
    last live values from the bag.
    """
    import numpy as np

    import msg_tools

    from ..analysis import curvature_stats
    from ..analysis.stream import StreamAnalysis, alpha_mean_field
    from ..engine import leader_indices, scenario_commands
    from ..experiments.summaries import read_bag_run, run_segments
    from ..theory.mean_field import paper_curvature_mean
    from . import interface

    reader = msg_tools.BagReader(path)
    counts = reader.check_counts()
    series = msg_tools.read_pose_frames(path)
    steps = series.stamps_ns // params.time_step_ns
    expected = np.arange(0, params.steps + 1, params.record_every)
    missing = int(np.setdiff1d(expected, steps).size)
    t_i = params.leader_start
    n, tau = params.n_particles, params.delay
    stream = StreamAnalysis(delay=tau, record_every=params.record_every, transient=t_i)
    for cmd in scenario_commands(params, leader_indices(params)):
        stream.apply(cmd)
    phi = np.empty(len(steps))
    kappa = np.empty(max(len(steps) - 1, 0))
    for k, step in enumerate(steps):
        out = stream.push(int(step), series.headings[k])
        phi[k] = out.polarization
        if k:
            kappa[k - 1] = out.kappa
    segments = run_segments(read_bag_run(path))
    end = segments[0].end_step                  # the first live change (None: none)
    kept = steps[1:] < (end if end is not None else np.inf)
    stats = None
    if np.count_nonzero(steps[1:][kept] >= t_i) >= 2:
        stats = curvature_stats(kappa[kept], transient=t_i, steps=steps[1:][kept])
    sigma = params.bias_strength
    live = {}
    for topic in (interface.CURVATURE, interface.RESPONSE_STAMPED):
        name = _bag_topic(topic)
        if counts.get(name) and end is None:
            last = None
            for m in reader.messages(name):
                last = m
            v = msg_tools.decode_vector3_stamped(last.data)
            live[topic] = (v.stamp_ns // params.time_step_ns, v.xyz.copy())
    response = float("nan")
    if end is None and stream.last is not None and sigma:
        response = stream.last.response         # the analyzer's own running ⟨κ⟩/σ
    elif stats is not None and sigma:
        response = stats.mean / sigma           # before the first live change only
    return {
        "steps": steps, "phi": phi, "kappa": kappa, "stats": stats, "sigma": sigma,
        "response": response,
        "response_error": (stats.mean_error / sigma if stats is not None and sigma
                           else float("nan")),
        "alpha_mean_field": alpha_mean_field(n, tau),
        "alpha_paper": n * paper_curvature_mean(n, tau, 1.0),
        "counts": counts, "missing_frames": missing, "expected_frames": int(expected.size),
        "live": live, "segments": segments,
    }


def print_analysis(r: dict, params) -> None:
    """The result of :func:`analyse_bag` on stdout: the bag's counts, Φ at 9 steps, the live
    changes, the κ statistics after t_I against the mean field, the analyzer's live values."""
    import numpy as np

    from . import interface

    steps, phi = r["steps"], r["phi"]
    poses = _bag_topic(interface.POSES)
    print(f"bag: {r['counts'].get(poses, 0)} frames on {poses} (expected "
          f"{r['expected_frames']}, missing {r['missing_frames']}); "
          f"{sum(r['counts'].values())} messages on {len(r['counts'])} topics "
          "(counts equal metadata.yaml)")
    if len(steps):
        idx = np.unique(np.linspace(0, len(steps) - 1, 9).round().astype(int))
        print("   step   polarization Φ")
        for i in idx:
            print(f"{steps[i]:7d}   {phi[i]:.6f}")
    segments = r.get("segments") or []
    end = segments[0].end_step if segments else None
    if end is not None:
        changes = "; ".join(f"{c.key} -> {c.value:g} from step {c.step}"
                            for seg in segments[1:] for c in seg.changes)
        print(f"live changes: {changes}: the statistics below cover steps < {end} (the "
              f"scenario's parameters); `delay-vicsek analyze BAG` analyses each of the "
              f"{len(segments)} segments")
    s = r["stats"]
    if s is None:
        print(f"κ statistics: fewer than 2 frames after t_I = {params.leader_start}"
              + (f" before step {end}" if end is not None else ""))
        return
    span = f"after t_I = {params.leader_start}" + (f", before step {end}" if end is not None
                                                   else "")
    print(f"{span} ({s.n} frames):")
    sel = (steps >= params.leader_start) & (steps < (end if end is not None else np.inf))
    print(f"  <Φ>        = {phi[sel].mean():.4f}")
    print(f"  <κ>        = {s.mean:.4e} ± {s.mean_error:.1e} (batch means)")
    print(f"  Var κ      = {s.var:.4e} ± {s.var_error:.1e}")
    if r["sigma"]:
        print(f"  σ = φ N_L/N = {r['sigma']:.4g}")
        print(f"  <κ>/σ      = {r['response']:.4f} ± {r['response_error']:.4f}")
        print(f"  mean field   1/(1 + τ(N−1)/N) = {r['alpha_mean_field']:.4f} "
              "(theory.mean_field.curvature_mean / σ)")
        print(f"  paper (printed) 1/((N−1)/N + τ) = {r['alpha_paper']:.4f}")
    live = r["live"]
    if interface.CURVATURE in live:
        step, v = live[interface.CURVATURE]
        print(f"analyzer (live, step {step}): <κ> = {v[1]:.4e}, Var κ = {v[2]:.4e}", end="")
        if interface.RESPONSE_STAMPED in live:
            print(f", <κ>/σ = {live[interface.RESPONSE_STAMPED][1][0]:.4f}")
        else:
            print()
