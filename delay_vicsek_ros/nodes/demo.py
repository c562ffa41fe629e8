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

The demo owns its nodes: they form a process group of their own (a terminal's Ctrl-C reaches the
demo only), start with the stop signals blocked until their handlers are in
(``runtime.stop_signals_held``), and are told the demo's pid (``runtime.launcher_env``): they
exit when it is gone. SIGINT, SIGTERM and SIGHUP to the demo stop every node (the recorder last)
before it exits with 128 + the signal; after SIGINT it analyses what was recorded. The launch
file checks its arguments with :func:`launch_settings` and passes :func:`node_parameters`.

This module imports no rclpy: the CLI loads it to register the sub-command.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

__all__ = ["register", "cmd_demo", "NODES", "analyse_bag", "node_parameters", "launch_settings"]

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


def node_parameters(output: str, overwrite: bool, rate_hz: float,
                    progress_period: float = 0.5) -> dict:
    """The node-only settings of the demo, {node name: {parameter: value}} in start order: what
    ``delay-vicsek demo`` writes to ``nodes.yaml`` and launch/demo.launch.py passes its nodes."""
    return {
        "recorder": {"output": output, "overwrite": bool(overwrite)},
        "analyzer": {"wait_for_subscribers": 1},
        "leader_controller": {},
        "simulator": {"consumers": "analyzer,recorder", "wait_for_script": True,
                      "exit_on_finish": True, "rate_hz": float(rate_hz),
                      "progress_period": float(progress_period)},
    }


def launch_settings(scenario: str, output: str, overwrite: str, rate_hz: str,
                    progress_period: float = 1.0) -> tuple[str, dict]:
    """The arguments of launch/demo.launch.py (as the launch strings), checked as the CLI checks
    them: ``(params file, node_parameters(...))``.

    ``scenario`` is a params file or a packaged scenario name, found and validated by the CLI's
    own ``params.load_config`` (unknown keys, ranges); ``overwrite`` is true/false (or 1/0),
    ``rate_hz`` a number >= 0. Anything else raises ParameterError, one line that names the
    argument and what is valid (for ``scenario``: the packaged scenarios).
    """
    import math

    from ..params import ParameterError, config_path, load_config

    try:
        path = config_path(scenario)
        load_config(path)
    except ParameterError as exc:
        raise ParameterError(f"launch argument scenario:={scenario}: {exc}") from None
    flag = overwrite.strip().lower()
    if flag not in ("true", "false", "1", "0"):
        raise ParameterError(f"launch argument overwrite:={overwrite} must be true or false")
    try:
        rate = float(rate_hz)
    except ValueError:
        rate = math.nan
    if not rate >= 0 or math.isinf(rate):
        raise ParameterError(f"launch argument rate_hz:={rate_hz} must be a number >= 0 (frames "
                             "per second; 0 = as fast as possible)")
    return (os.path.abspath(path),
            node_parameters(output, flag in ("true", "1"), rate, progress_period))


def _write_params_files(params, out: str, logdir: str, force: bool, rate: float) -> tuple:
    """The scenario as a ``/**`` params file (every node loads it) and the node-only settings."""
    import yaml

    scenario = os.path.join(logdir, "scenario.yaml")
    nodes = os.path.join(logdir, "nodes.yaml")
    with open(scenario, "w", encoding="utf-8") as fh:
        yaml.safe_dump({"/**": {"ros__parameters": params.to_dict()}}, fh, sort_keys=False)
    node_params = {f"/{name}": {"ros__parameters": values}
                   for name, values in node_parameters(out, force, rate).items() if values}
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
    """One node process, started with the stop signals blocked (:func:`runtime.stop_signals_held`
    in :func:`cmd_demo`) in the process group ``group`` (0: a new one, led by this node)."""

    def __init__(self, name: str, argv: list[str], env: dict, logdir: str, group: int):
        self.name = name
        self.log_path = os.path.join(logdir, f"{name}.log")
        self._log = open(self.log_path, "wb")
        if sys.version_info >= (3, 11):
            grouping = {"process_group": group}
        else:                                       # (Python 3.10: no process_group)
            grouping = {"preexec_fn": lambda: os.setpgid(0, group)}
        self.proc = subprocess.Popen(argv, env=env, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, **grouping)

    def poll(self):
        return self.proc.poll()

    def interrupt(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)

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


class _Stopped(KeyboardInterrupt):
    """A stop signal (SIGINT, SIGTERM, SIGHUP) to the demo; ``signum`` says which (the CLI
    exits with 128 + signum)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


class _Signals:
    """The demo's stop signals (main thread; a signal that is ignored, e.g. SIGINT of a
    background job or SIGHUP under ``nohup``, stays ignored).

    Until :meth:`teardown` the first signal raises :class:`_Stopped`; from then on (the nodes
    are being stopped) a signal only sets ``hurry``: the nodes still running are killed at once
    instead of being waited for. So a signal never cuts the teardown short and leaves a node
    behind.
    """

    def __init__(self) -> None:
        self.signum = 0
        self.hurry = False
        self._raising = True
        self._saved: dict = {}

    def _handler(self, signum, frame) -> None:  # noqa: ARG002
        self.signum = self.signum or signum
        if self._raising:
            self._raising = False
            raise _Stopped(signum)
        self.hurry = True

    def teardown(self) -> None:
        self._raising = False

    def __enter__(self) -> "_Signals":
        from .runtime import STOP_SIGNALS

        for signum in STOP_SIGNALS:
            if signal.getsignal(signum) != signal.SIG_IGN:
                self._saved[signum] = signal.signal(signum, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        for signum, previous in self._saved.items():
            signal.signal(signum, previous if previous is not None else signal.SIG_DFL)


def _stop(nodes: dict, names, timeout: float, signals: _Signals) -> dict:
    """SIGINT to the nodes ``names``, then their exit statuses (None: still running after
    ``timeout`` s, or a second signal came)."""
    names = [n for n in names if n in nodes]
    for n in names:
        nodes[n].interrupt()
    t_end = time.monotonic() + timeout
    while (time.monotonic() < t_end and not signals.hurry
           and any(nodes[n].poll() is None for n in names)):
        time.sleep(0.05)
    return {n: nodes[n].poll() for n in names}


def _say(text: str, file=None) -> None:
    """Print, unless the terminal is gone (after a SIGHUP)."""
    try:
        print(text, file=file or sys.stdout, flush=True)
    except OSError:
        pass


# --------------------------------------------------------------------------- the run
def cmd_demo(args) -> int:
    from ..cli_args import check_output_bag, step_progress
    from ..errors import UserError
    from .runtime import launcher_env, ros_env, stop_signals_held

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
    check_output_bag(out, args.force)
    logdir = out.rstrip(os.sep) + ".logs"
    os.makedirs(logdir, exist_ok=True)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    scenario, node_file = _write_params_files(params, out, logdir, args.force, args.rate)
    env = launcher_env(ros_env(domain))
    print(f"demo: scenario {args.config}: N={params.n_particles} tau={params.delay} "
          f"eta={params.noise:g} v0={params.speed:g} rule={params.leader_rule} "
          f"phi={params.turn_angle:g} N_L={params.n_leaders} t_I={params.leader_start} "
          f"steps={params.steps} seed={params.seed}")
    print(f"demo: starting {', '.join(NODES)} (ROS_DOMAIN_ID={domain}, "
          f"ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; logs in {logdir})", flush=True)

    from .identity import CONFLICT_STATUS

    nodes: dict[str, _Node] = {}
    conflicts: list[str] = []
    update, close_bar = step_progress(params.steps, "simulating (nodes)", args.quiet)
    t0 = time.monotonic()
    wall = 0.0
    signals = _Signals()
    try:
        with signals:
            try:
                # the nodes start with the stop signals blocked (a signal for the demo in the
                # meantime comes after the loop, with every node in `nodes`); they form one
                # process group of their own, so a Ctrl-C at the terminal reaches the demo
                # only, which stops them in order
                with stop_signals_held():
                    group = 0
                    for name in NODES:
                        argv = [sys.executable, "-m", f"delay_vicsek_ros.nodes.{name}",
                                "--ros-args", "--params-file", scenario, "--params-file",
                                node_file]
                        nodes[name] = _Node(name, argv, env, logdir, group)
                        group = group or nodes[name].proc.pid
                _follow(nodes, update, params.steps, t0, args.timeout)
                wall = time.monotonic() - t0
                signals.teardown()
                codes = _stop(nodes, ("leader_controller", "analyzer"), 15.0, signals)
                codes.update(_stop(nodes, ("recorder",), 20.0, signals))
                conflicts = [n for n, c in codes.items() if c == CONFLICT_STATUS]
                bad = {n: c for n, c in codes.items() if c not in (0, CONFLICT_STATUS)}
                if bad and not signals.signum:      # (a signal now: killed, not failed)
                    name = next(iter(bad))
                    raise _NodeDied(name, bad[name], nodes[name], "did not stop cleanly on SIGINT")
            except _Stopped:
                signals.teardown()
                wall = time.monotonic() - t0
                _stop(nodes, [n for n in NODES if n != "recorder"], 10.0, signals)
                _stop(nodes, ["recorder"], 15.0, signals)
            except _NodeDied as exc:
                signals.teardown()
                _stop(nodes, list(reversed(NODES)), 10.0, signals)
                _say(f"delay-vicsek: error: {exc}", sys.stderr)
                return 1
            finally:
                signals.teardown()
                close_bar()
                for node in nodes.values():
                    node.kill()
                    node.close()
    except _Stopped:            # (the signal came while a failed node was reported)
        wall = time.monotonic() - t0

    if signals.signum and signals.signum != signal.SIGINT:
        name = signal.Signals(signals.signum).name
        _say(f"demo: stopped by {name}; the nodes are stopped"
             + (f", bag: {out}" if os.path.exists(out) else ", no bag was recorded"),
             sys.stderr)
        return 128 + signals.signum
    if signals.signum:
        _say("demo: interrupted; analysing what was recorded", sys.stderr)
    print(f"demo: nodes done in {wall:.1f} s; bag: {out}")
    try:
        result = analyse_bag(out, params)
    except Exception as exc:  # noqa: BLE001 - report, do not hide the run
        import msg_tools
        if isinstance(exc, (msg_tools.BagError, msg_tools.MsgError, ValueError)):
            print(f"delay-vicsek: error: cannot analyse the bag {out}: {exc}", file=sys.stderr)
            return 130 if signals.signum else 1
        raise
    print_analysis(result, params)
    if not args.no_plot:
        png = args.plot or out.rstrip(os.sep) + ".png"
        print(f"plot: {plot_analysis(result, params, png)}")
    if signals.signum:
        return 130
    if conflicts:
        print(f"delay-vicsek: error: another publisher sent messages on the run's topics; "
              f"{' and '.join(conflicts)} refused them (their 'conflict' events are in the bag, "
              f"their last lines in {logdir})", file=sys.stderr)
        return 1
    return 0 if result["missing_frames"] == 0 else 1


def _follow(nodes: dict, update, steps: int, t0: float, timeout: float) -> None:
    """Until the simulator has finished: the progress (``update(step)``, None: none) from its
    log; _NodeDied when a node exits early or the run takes longer than ``timeout`` s."""
    sim_log = open(nodes["simulator"].log_path, encoding="utf-8", errors="replace")
    try:
        while True:
            for name, node in nodes.items():
                rc = node.poll()
                if rc is None or (name == "simulator" and rc == 0):
                    continue
                raise _NodeDied(name, rc, node)
            for line in sim_log.readlines():
                m = _PROGRESS.search(line)
                if m and update is not None:
                    update(int(m.group(1)))
            if nodes["simulator"].poll() == 0:
                break
            if time.monotonic() - t0 > timeout:
                raise _NodeDied("simulator", None, nodes["simulator"],
                                f"did not finish within --timeout {timeout:g} s")
            time.sleep(0.2)
    finally:
        sim_log.close()
    if update is not None:
        update(steps)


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
    segments = run_segments(read_bag_run(path))
    end = segments[0].end_step                  # the first live change (None: none)
    kept = steps[1:] < (end if end is not None else np.inf)
    stats = None
    if np.count_nonzero(steps[1:][kept] >= t_i) >= 2:
        stats = curvature_stats(kappa[kept], transient=t_i, steps=steps[1:][kept])
    sigma = params.bias_strength
    live = {}
    for topic in (I.CURVATURE, I.RESPONSE_STAMPED):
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
    if I.CURVATURE in live:
        step, v = live[I.CURVATURE]
        print(f"analyzer (live, step {step}): <κ> = {v[1]:.4e}, Var κ = {v[2]:.4e}", end="")
        if I.RESPONSE_STAMPED in live:
            print(f", <κ>/σ = {live[I.RESPONSE_STAMPED][1][0]:.4f}")
        else:
            print()


def plot_analysis(r: dict, params, path: str) -> str:
    """The analysis of :func:`analyse_bag` as a PNG at ``path`` (:func:`analysis_figure`)."""
    fig = analysis_figure(r, params)
    path = os.fspath(path)
    if os.path.dirname(path):
        os.makedirs(os.path.dirname(path), exist_ok=True)
    fig.savefig(path, format="png")
    return path


def analysis_figure(r: dict, params):
    """Φ(t) (left) and κ(t) (right: its moving average, the running ⟨κ⟩ after t_I, the
    mean-field level), t_I marked and labelled in both, the κ axis holding every curve."""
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
        shown = [smooth, [0.0]]
        keep = ks >= t_i
        if keep.sum() >= w:
            # the running mean over its first frames is the noise of one frame (tens of times
            # the mean): drawn, like the moving average, once it averages w frames
            run = (np.cumsum(kappa[keep]) / np.arange(1, keep.sum() + 1))[w - 1:]
            bx.plot(ks[keep][w - 1:], run, lw=1.8, color="C1",
                    label=rf"running $\langle\kappa\rangle$ since $t_I$ (from {w} frames)")
            shown.append(run)
        if r["sigma"]:
            level = r["alpha_mean_field"] * r["sigma"]
            bx.axhline(level, color="C3", ls="--", lw=1,
                       label=r"mean field $\sigma/(1+\tau(N-1)/N)$")
            shown.append([level])
        bx.axhline(0.0, color="k", lw=0.5)
        lo = min(float(np.min(v)) for v in shown)
        hi = max(float(np.max(v)) for v in shown)
        pad = 0.08 * (hi - lo) or 1e-6
        bx.set_ylim(lo - pad, hi + pad)          # every curve whole, nothing clipped
    if 0 < t_i <= params.steps:
        for a in (ax, bx):
            a.axvline(t_i, color="k", ls=":", lw=0.8, label=rf"$t_I$ = {t_i}: leaders start")
        ax.legend(fontsize="small", loc="best")
    bx.set_xlabel("t [steps]")
    bx.set_ylabel(r"$\kappa(t)$")
    bx.set_title(r"curvature; bias from $t_I$" if r["sigma"] else "curvature")
    bx.legend(fontsize="small", loc="best")
    return fig
