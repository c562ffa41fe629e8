"""``delay-vicsek demo``: the launcher of the four nodes as separate processes.

What a launch file would do, without ``launch``: start recorder, analyzer, leader_controller and
simulator (``python -m delay_vicsek_ros.nodes.<name>``) with loopback-only discovery on a ROS
domain of their own, run the scenario (default ``config/demo.yaml``: linear response to 50
biased leaders at N = 1000, τ = 2, 4000 steps), show its progress, stop the nodes with SIGINT
once the simulator has finished, then hand the recorded MCAP bag to :mod:`.demo_report`
(``analyse_bag``, ``print_analysis``: Φ(t), ⟨κ⟩, Var κ and ⟨κ⟩/σ against the mean-field
slope) and its result to ``report.plot_analysis`` (the PNG).

The simulator runs with flow control (``consumers: analyzer,recorder``): every frame reaches
both, and the demo checks that the bag holds every step. Node logs go to ``OUT.logs/``. The ROS
domain is ``--domain-id``, else an exported ``ROS_DOMAIN_ID``, else one derived from the process
id.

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

__all__ = ["register", "cmd_demo", "NODES", "node_parameters", "launch_settings",
           "default_domain_id"]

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
    from ..report import plot_analysis
    from .demo_report import analyse_bag, print_analysis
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
