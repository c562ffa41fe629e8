"""How a node process runs: the environment (loopback-only discovery), the executor and the
Jazzy ``main`` of every node. No rclpy at import (``delay-vicsek demo`` uses :func:`ros_env`)."""
from __future__ import annotations

import os
import signal
import sys
from typing import Mapping

from ..engine import CommandError
from ..params import ParameterError
from .interface import NodeError

__all__ = ["ros_env", "ensure_localhost_default", "make_executor", "request_exit", "run_node",
           "check_ros_args", "DISCOVERY"]

DISCOVERY = "ROS_AUTOMATIC_DISCOVERY_RANGE"


# ------------------------------------------------------------------------------ environment
def ros_env(domain_id: int, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment for a ROS process: loopback-only discovery on domain ``domain_id`` (ROS
    allows 0..232)."""
    if isinstance(domain_id, bool) or not isinstance(domain_id, int) or not 0 <= domain_id <= 232:
        raise NodeError(f"ROS domain id {domain_id!r} must be an integer in [0, 232]")
    env = dict(os.environ if base is None else base)
    env[DISCOVERY] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.pop("ROS_LOCALHOST_ONLY", None)          # deprecated in Jazzy; the range decides
    env.pop("ROS_STATIC_PEERS", None)
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def ensure_localhost_default(environ: dict | None = None) -> None:
    """Nodes default to loopback-only discovery unless ROS_AUTOMATIC_DISCOVERY_RANGE is set to
    a value (e.g. SUBNET on a robot network): a node started by hand never floods a LAN by
    accident. Set but empty counts as unset (rcl would read it as SUBNET). Must run before
    ``rclpy.init()`` (rcl reads the variable there)."""
    env = os.environ if environ is None else environ
    if not env.get(DISCOVERY, "").strip():
        env[DISCOVERY] = "LOCALHOST"


# -------------------------------------------------------------------------------- main loop
def make_executor():
    """rclpy's C++ EventsExecutor (``rclpy.experimental``, shipped with Jazzy): about twice the
    frame rate of the Python SingleThreadedExecutor, whose per-callback cost (rebuilding the wait
    set over every entity) was the bottleneck. ``DELAY_VICSEK_EXECUTOR=single_threaded`` falls
    back to the Python executor."""
    choice = os.environ.get("DELAY_VICSEK_EXECUTOR", "events")
    if choice == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    if choice == "single_threaded":
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor()
    raise NodeError(f"DELAY_VICSEK_EXECUTOR={choice!r} must be 'events' or 'single_threaded'")


def request_exit(node, reason: str = "done") -> None:
    """End :func:`run_node`'s spin from inside the node (e.g. the simulator's exit_on_finish)."""
    node.done = True
    fut = getattr(node, "stop_future", None)
    if fut is not None and not fut.done():
        fut.set_result(reason)


def check_ros_args(args: list[str]) -> None:
    """The checks rcl would turn into a traceback: every ``--params-file`` must be a readable
    file. NodeError naming the file otherwise."""
    for k, arg in enumerate(args):
        if arg == "--params-file":
            path = args[k + 1] if k + 1 < len(args) else None
            if path is None:
                raise NodeError("--params-file needs a file name")
            if not os.path.isfile(path) or not os.access(path, os.R_OK):
                raise NodeError(f"--params-file {path}: no such readable file")


def run_node(factory, args: list[str] | None = None) -> int:
    """The Jazzy main of every node: init, build, spin, clean up.

    SIGINT and SIGTERM end the spin between callbacks (never inside one): rclpy's own signal
    handlers are not installed (they would shut the context down at once), ours completes a
    future the executor spins on. The node then finishes its work in ``shutdown(executor)``
    (the recorder drains and closes its bag, the analyzer waits until its last outputs are
    acknowledged) before ``destroy_node`` and ``rclpy.try_shutdown``. A node calls
    :func:`request_exit` to end by itself. Returns the exit status: 0, 2 for bad parameters
    or arguments, or the node's ``exit_status``.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions
    from rclpy.task import Future

    args = list(sys.argv if args is None else args)
    ensure_localhost_default()
    try:
        check_ros_args(args)
    except NodeError as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        return 2
    stop = Future()

    def on_signal(signum, frame):   # noqa: ARG001 - runs between callbacks, in the main thread
        if not stop.done():
            stop.set_result(signal.Signals(signum).name)

    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:   # noqa: BLE001 - rcl's argument errors: one line, not a traceback
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"error: ROS arguments rejected: {first}", file=sys.stderr, flush=True)
        return 2
    old_int = signal.signal(signal.SIGINT, on_signal)
    old_term = signal.signal(signal.SIGTERM, on_signal)
    node = None
    status = 0
    try:
        try:
            node = factory()
            executor = make_executor()
        except (ParameterError, NodeError, CommandError) as exc:
            print(f"error: {exc}", file=sys.stderr, flush=True)
            return 2
        node.stop_future = stop
        # a Python signal handler only runs when the main thread executes Python code: this
        # idle timer gives it the chance while the C++ executor waits (steady: it must run
        # whatever ROS time does)
        node.create_timer(0.2, lambda: None, clock=node.steady_clock)
        executor.add_node(node)
        # (a timeout is needed: the Jazzy EventsExecutor's spin_until_future_complete without
        # one never runs the node's timers)
        while rclpy.ok() and not stop.done() and not getattr(node, "done", False):
            executor.spin_until_future_complete(stop, timeout_sec=1.0)
        if hasattr(node, "shutdown"):
            node.shutdown(executor)
        status = int(getattr(node, "exit_status", 0))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
