"""``delay-vicsek demo``: the four nodes as separate processes, then the analysis of the bag.

What a launch file would do, without ``launch``: start recorder, analyzer, leader_controller and
simulator (``python -m delay_vicsek_ros.nodes.<name>``) with loopback-only discovery on a ROS
domain of their own, run the scenario (default ``config/demo.yaml``: linear response to 50
biased leaders at N = 1000, τ = 2, 4000 steps), stop the nodes with SIGINT once the simulator has
finished, then read the recorded MCAP bag with msg_tools and print Φ(t), ⟨κ⟩, Var κ and
⟨κ⟩/σ against the mean-field slope, and write a PNG.

The simulator runs with flow control (``consumers: analyzer,recorder``): every frame reaches
both, and the demo checks that the bag holds every step. Node logs go to ``OUT.logs/``. The ROS
domain is ``--domain-id``, else an exported ``ROS_DOMAIN_ID``, else one derived from the process
id. The bag's report comes from ``analysis.stream.StreamAnalysis``, the analyzer's own class.

This module imports no rclpy: the CLI loads it to register the sub-command.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

__all__ = ["register", "cmd_demo", "NODES", "analyse_bag"]

NODES = ("recorder", "analyzer", "leader_controller", "simulator")   # start order
_PROGRESS = re.compile(r"progress step=(\d+)/(\d+)")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "demo", help="run the four ROS 2 nodes as processes on a scenario, record an MCAP bag, "
        "print its analysis and plot it",
        description="Start simulator, leader_controller, analyzer and recorder as separate "
        "processes (localhost-only discovery, a ROS domain of their own), run the scenario, stop "
        "them with SIGINT, then analyse the recorded bag.")
    p.add_argument("config", nargs="?", default="demo",
                   help="scenario YAML or packaged name (default: demo)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a parameter (repeatable), e.g. --set delay=5")
    p.add_argument("--seed", type=int, help="seed (same as --set seed=S)")
    p.add_argument("--steps", type=int, help="number of steps (same as --set steps=T)")
    p.add_argument("--out", default="runs/demo", help="bag directory (default: runs/demo)")
    p.add_argument("--force", action="store_true", help="overwrite an existing bag")
    p.add_argument("--plot", help="PNG path (default: OUT.png)")
    p.add_argument("--no-plot", action="store_true", help="skip the plot")
    p.add_argument("--rate", type=float, default=0.0,
                   help="frames per second of wall time (default 0: as fast as the nodes go)")
    p.add_argument("--domain-id", type=int,
                   help="ROS domain id in [0, 232] (default: $ROS_DOMAIN_ID if exported, else "
                   "one of 1..100 derived from the process id)")
    p.add_argument("--timeout", type=float, default=300.0,
                   help="give up after this many seconds (default 300)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_demo)


# --------------------------------------------------------------------------- set-up
def _params(args):
    from ..cli_args import overrides
    from ..params import load_config

    return load_config(args.config, overrides(args))


def _write_params_files(params, out: str, logdir: str, force: bool, rate: float) -> tuple:
    """The scenario as a ``/**`` params file (every node loads it) and the node-only settings."""
    import yaml

    scenario = os.path.join(logdir, "scenario.yaml")
    nodes = os.path.join(logdir, "nodes.yaml")
    with open(scenario, "w", encoding="utf-8") as fh:
        yaml.safe_dump({"/**": {"ros__parameters": params.to_dict()}}, fh, sort_keys=False)
    node_params = {
        "/simulator": {"ros__parameters": {
            "consumers": "analyzer,recorder", "wait_for_script": True, "exit_on_finish": True,
            "rate_hz": float(rate), "progress_period": 0.5}},
        "/analyzer": {"ros__parameters": {"wait_for_subscribers": 1}},
        "/recorder": {"ros__parameters": {"output": out, "overwrite": bool(force)}},
    }
    with open(nodes, "w", encoding="utf-8") as fh:
        yaml.safe_dump(node_params, fh, sort_keys=False)
    return scenario, nodes


def default_domain_id(environ=None) -> int:
    """An exported ROS_DOMAIN_ID (if it is an integer in [0, 232]), else 1..100 from the pid."""
    text = (os.environ if environ is None else environ).get("ROS_DOMAIN_ID", "").strip()
    if text:
        try:
            value = int(text)
        except ValueError:
            value = -1
        if not 0 <= value <= 232:
            from ..errors import UserError
            raise UserError(f"ROS_DOMAIN_ID={text!r} must be an integer in [0, 232]")
        return value
    return 1 + os.getpid() % 100


class _Node:
    def __init__(self, name: str, argv: list[str], env: dict, logdir: str):
        self.name = name
        self.log_path = os.path.join(logdir, f"{name}.log")
        self._log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(argv, env=env, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL)

    def poll(self):
        return self.proc.poll()

    def interrupt(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)

    def wait(self, timeout: float) -> int | None:
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(5)

    def close(self) -> None:
        self._log.close()

    def tail(self, lines: int = 8) -> str:
        try:
            with open(self.log_path, encoding="utf-8", errors="replace") as fh:
                return "".join(fh.readlines()[-lines:]).rstrip()
        except OSError:
            return ""


def _stop(nodes: dict, names, timeout: float) -> dict:
    for n in names:
        nodes[n].interrupt()
    codes = {}
    t_end = time.monotonic() + timeout
    for n in names:
        codes[n] = nodes[n].wait(max(0.1, t_end - time.monotonic()))
    return codes


# --------------------------------------------------------------------------- the run
def cmd_demo(args) -> int:
    from ..errors import UserError
    from .runtime import ros_env

    params = _params(args)
    if args.rate < 0:
        raise UserError(f"--rate {args.rate:g} must be >= 0 (frames per second; 0 = as fast as "
                        "possible)")
    if args.timeout <= 0:
        raise UserError(f"--timeout {args.timeout:g} must be > 0 seconds")
    domain = default_domain_id() if args.domain_id is None else args.domain_id
    if not 0 <= domain <= 232:
        raise UserError(f"--domain-id {domain} must be in [0, 232]")
    out = os.path.abspath(args.out)
    if os.path.exists(out) and not args.force:
        raise UserError(f"output bag {out} exists; use --force to overwrite it")
    logdir = out.rstrip(os.sep) + ".logs"
    os.makedirs(logdir, exist_ok=True)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    scenario, node_file = _write_params_files(params, out, logdir, args.force, args.rate)
    env = ros_env(domain)
    print(f"demo: scenario {args.config}: N={params.n_particles} tau={params.delay} "
          f"eta={params.noise:g} v0={params.speed:g} rule={params.leader_rule} "
          f"phi={params.turn_angle:g} N_L={params.n_leaders} t_I={params.leader_start} "
          f"steps={params.steps} seed={params.seed}")
    print(f"demo: starting {', '.join(NODES)} (ROS_DOMAIN_ID={domain}, "
          f"ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; logs in {logdir})", flush=True)

    nodes: dict[str, _Node] = {}
    bar = None
    t0 = time.monotonic()
    interrupted = False
    try:
        for name in NODES:
            argv = [sys.executable, "-m", f"delay_vicsek_ros.nodes.{name}", "--ros-args",
                    "--params-file", scenario, "--params-file", node_file]
            nodes[name] = _Node(name, argv, env, logdir)
        if not args.quiet:
            from tqdm import tqdm
            bar = tqdm(total=params.steps, desc="simulating (nodes)", unit="step",
                       file=sys.stderr, mininterval=0.5, dynamic_ncols=True, leave=False)
        sim_log = open(nodes["simulator"].log_path, encoding="utf-8", errors="replace")
        shown = 0
        try:
            while True:
                for name, node in nodes.items():
                    rc = node.poll()
                    if rc is None or (name == "simulator" and rc == 0):
                        continue
                    raise _NodeDied(name, rc, node)
                for line in sim_log.readlines():
                    m = _PROGRESS.search(line)
                    if m and bar is not None:
                        step = int(m.group(1))
                        bar.update(max(0, step - shown))
                        shown = max(shown, step)
                if nodes["simulator"].poll() == 0:
                    break
                if time.monotonic() - t0 > args.timeout:
                    raise _NodeDied("simulator", None, nodes["simulator"],
                                    f"did not finish within --timeout {args.timeout:g} s")
                time.sleep(0.2)
        finally:
            sim_log.close()
        if bar is not None:
            bar.update(params.steps - shown)
        wall = time.monotonic() - t0
        codes = _stop(nodes, ("leader_controller", "analyzer"), 15.0)
        codes.update(_stop(nodes, ("recorder",), 20.0))
        bad = {n: c for n, c in codes.items() if c != 0}
        if bad:
            raise _NodeDied(next(iter(bad)), bad[next(iter(bad))], nodes[next(iter(bad))],
                            "did not stop cleanly on SIGINT")
    except KeyboardInterrupt:
        interrupted = True
        wall = time.monotonic() - t0
        _stop(nodes, [n for n in NODES if n != "recorder" and n in nodes], 10.0)
        if "recorder" in nodes:
            _stop(nodes, ["recorder"], 15.0)
    except _NodeDied as exc:
        _stop(nodes, [n for n in reversed(NODES) if n in nodes], 10.0)
        print(f"delay-vicsek: error: {exc}", file=sys.stderr)
        return 1
    finally:
        if bar is not None:
            bar.close()
        for node in nodes.values():
            node.kill()
            node.close()

    if interrupted:
        print("demo: interrupted; analysing what was recorded", file=sys.stderr)
    print(f"demo: nodes done in {wall:.1f} s; bag: {out}")
    try:
        result = analyse_bag(out, params)
    except Exception as exc:  # noqa: BLE001 - report, do not hide the run
        import msg_tools
        if isinstance(exc, (msg_tools.BagError, msg_tools.MsgError, ValueError)):
            print(f"delay-vicsek: error: cannot analyse the bag {out}: {exc}", file=sys.stderr)
            return 1
        raise
    print_analysis(result, params)
    if not args.no_plot:
        png = args.plot or out.rstrip(os.sep) + ".png"
        print(f"plot: {plot_analysis(result, params, png)}")
    if interrupted:
        return 130
    return 0 if result["missing_frames"] == 0 else 1


class _NodeDied(Exception):
    def __init__(self, name, rc, node, what=None):
        what = what or f"exited with status {rc} before the run finished"
        tail = node.tail()
        super().__init__(f"node {name} {what}; log {node.log_path}"
                         + (f", last lines:\n{tail}" if tail else ""))


# --------------------------------------------------------------------------- analysis
def _bag_topic(name: str) -> str:
    return "/" + name      # the recorder stores names relative to its namespace


def analyse_bag(path: str, params) -> dict:
    """Offline analysis of a recorded bag: its frames pushed through
    ``analysis.stream.StreamAnalysis`` (the analyzer node's class) with the scenario's leader
    commands (as the simulator applies them), plus batch-means error bars.

    Returns a dict: steps (T,), phi (T,), kappa (T-1,) (kappa[k] at steps[k+1]), the κ
    statistics after t_I, σ, ⟨κ⟩/σ, the mean-field slopes, the message counts, the frames
    missing from the step sequence, and the analyzer's last live values from the bag.
    """
    import numpy as np

    import msg_tools

    from ..analysis import curvature_stats
    from ..analysis.stream import StreamAnalysis, alpha_mean_field
    from ..engine import leader_indices, scenario_commands
    from ..theory.mean_field import paper_curvature_mean
    from . import interface as I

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
    stats = None
    if np.count_nonzero(steps[1:] >= t_i) >= 2:
        stats = curvature_stats(kappa, transient=t_i, steps=steps[1:])
    sigma = params.bias_strength
    live = {}
    for topic in (I.CURVATURE, I.RESPONSE_STAMPED):
        name = _bag_topic(topic)
        if counts.get(name):
            last = None
            for m in reader.messages(name):
                last = m
            v = msg_tools.decode_vector3_stamped(last.data)
            live[topic] = (v.stamp_ns // params.time_step_ns, v.xyz.copy())
    response = float("nan")
    if stream.last is not None and sigma:
        response = stream.last.response
    return {
        "steps": steps, "phi": phi, "kappa": kappa, "stats": stats, "sigma": sigma,
        "response": response,
        "response_error": (stats.mean_error / sigma if stats is not None and sigma
                           else float("nan")),
        "alpha_mean_field": alpha_mean_field(n, tau),
        "alpha_paper": n * paper_curvature_mean(n, tau, 1.0),
        "counts": counts, "missing_frames": missing, "expected_frames": int(expected.size),
        "live": live,
    }


def print_analysis(r: dict, params) -> None:
    import numpy as np

    from . import interface as I

    steps, phi = r["steps"], r["phi"]
    poses = _bag_topic(I.POSES)
    print(f"bag: {r['counts'].get(poses, 0)} frames on {poses} (expected "
          f"{r['expected_frames']}, missing {r['missing_frames']}); "
          f"{sum(r['counts'].values())} messages on {len(r['counts'])} topics "
          "(counts equal metadata.yaml)")
    if len(steps):
        idx = np.unique(np.linspace(0, len(steps) - 1, 9).round().astype(int))
        print("   step   polarization Φ")
        for i in idx:
            print(f"{steps[i]:7d}   {phi[i]:.6f}")
    s = r["stats"]
    if s is None:
        print(f"κ statistics: fewer than 2 frames after t_I = {params.leader_start}")
        return
    print(f"after t_I = {params.leader_start} ({s.n} frames):")
    print(f"  <Φ>        = {phi[steps >= params.leader_start].mean():.4f}")
    print(f"  <κ>        = {s.mean:.4e} ± {s.mean_error:.1e} (batch means)")
    print(f"  Var κ      = {s.var:.4e} ± {s.var_error:.1e}")
    if r["sigma"]:
        print(f"  σ = φ N_L/N = {r['sigma']:.4g}")
        print(f"  <κ>/σ      = {r['response']:.4f} ± {r['response_error']:.4f}")
        print(f"  mean field   1/(1 + τ(N−1)/N) = {r['alpha_mean_field']:.4f} "
              "(theory.mean_field.curvature_mean / σ)")
        print(f"  paper (printed) 1/((N−1)/N + τ) = {r['alpha_paper']:.4f}")
    live = r["live"]
    if I.CURVATURE in live:
        step, v = live[I.CURVATURE]
        print(f"analyzer (live, step {step}): <κ> = {v[1]:.4e}, Var κ = {v[2]:.4e}", end="")
        if I.RESPONSE_STAMPED in live:
            print(f", <κ>/σ = {live[I.RESPONSE_STAMPED][1][0]:.4f}")
        else:
            print()


def plot_analysis(r: dict, params, path: str) -> str:
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    steps, phi, kappa = r["steps"], r["phi"], r["kappa"]
    fig = Figure(figsize=(10, 4.2), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    ax, bx = fig.subplots(1, 2)
    ax.plot(steps, phi, lw=0.8)
    ax.set_xlabel("t [steps]")
    ax.set_ylabel(r"$\Phi(t)$")
    ax.set_title(f"polarization, N={params.n_particles}, τ={params.delay}, η={params.noise:g}")
    t_i = params.leader_start
    if len(kappa):
        ks = steps[1:]
        w = max(1, min(100, len(kappa) // 20))
        smooth = np.convolve(kappa, np.ones(w) / w, mode="valid")
        bx.plot(ks[w - 1:], smooth, lw=0.8, color="C0",
                label=rf"$\kappa(t)$, {w}-step moving average")
        keep = ks >= t_i
        if keep.sum() >= 1:
            run = np.cumsum(kappa[keep]) / np.arange(1, keep.sum() + 1)
            bx.plot(ks[keep], run, lw=1.8, color="C1", label=r"running $\langle\kappa\rangle$")
        if r["sigma"]:
            bx.axhline(r["alpha_mean_field"] * r["sigma"], color="C3", ls="--", lw=1,
                       label=r"mean field $\sigma/(1+\tau(N-1)/N)$")
        bx.axhline(0.0, color="k", lw=0.5)
        if smooth.size:
            lo, hi = np.percentile(smooth, [0.5, 99.5])
            pad = 0.15 * (hi - lo) or 1e-6
            bx.set_ylim(min(lo, 0.0) - pad, max(hi, r["alpha_mean_field"] * r["sigma"]) + pad)
    for a in (ax, bx):
        if 0 < t_i <= params.steps:
            a.axvline(t_i, color="k", ls=":", lw=0.8)
    bx.set_xlabel("t [steps]")
    bx.set_ylabel(r"$\kappa(t)$")
    bx.set_title(r"curvature; bias from $t_I$" if r["sigma"] else "curvature")
    bx.legend(fontsize="small", loc="lower right")
    path = os.fspath(path)
    if os.path.dirname(path):
        os.makedirs(os.path.dirname(path), exist_ok=True)
    fig.savefig(path, format="png")
    return path
