"""How a node process runs: the environment (loopback-only discovery), the executor, the stop
signals, the watch on the launcher, and the Jazzy ``main`` of every node. No rclpy at import
(``delay-vicsek demo`` uses :func:`ros_env` and :func:`stop_signals_held`)."""
from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
from typing import Mapping

from ..engine import CommandError
from ..params import ParameterError
from .interface import NodeError

__all__ = ["ros_env", "ensure_localhost_default", "make_executor", "request_exit", "run_node",
           "check_ros_args", "launcher_env", "stop_signals_held", "watched_parent", "LauncherGone",
           "DISCOVERY", "LAUNCHER_PID", "STOP_SIGNALS", "keep_freed_memory", "wait_delivered"]

DISCOVERY = "ROS_AUTOMATIC_DISCOVERY_RANGE"
#: the environment variable by which a launcher names itself to its nodes (see watched_parent)
LAUNCHER_PID = "DELAY_VICSEK_LAUNCHER_PID"
#: the signals that stop a node cleanly (SIGHUP only where it is not ignored, as under nohup)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: how often a node looks at its parent (the idle timer's period), seconds
WATCH_PERIOD = 0.2


#: glibc malloc's thresholds in a node (mallopt): a freed block up to MMAP_THRESHOLD bytes (glibc's
#: largest on 64-bit) stays in the heap, up to TRIM_THRESHOLD bytes of free heap are kept
MMAP_THRESHOLD = 32 << 20
TRIM_THRESHOLD = 256 << 20
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3


def keep_freed_memory(environ: Mapping[str, str] | None = None) -> bool:
    """Have glibc's malloc keep freed frame-sized blocks for the next frame.

    By default a block of more than 128 kB at first (then as large as the largest freed one)
    is mapped for each allocation and unmapped when freed, and free heap beyond twice that
    goes back to the kernel: every frame's copies (rclpy's take of a 5.6 MB message at
    N = 10⁵, the encoded poses, the bag's chunks) paid their page faults again. The price: a
    node keeps up to TRIM_THRESHOLD bytes of free heap. Not done where the user set glibc's own
    ``MALLOC_MMAP_THRESHOLD_`` or ``MALLOC_TRIM_THRESHOLD_``, nor off glibc; returns whether it
    was done."""
    env = os.environ if environ is None else environ
    if "MALLOC_MMAP_THRESHOLD_" in env or "MALLOC_TRIM_THRESHOLD_" in env:
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)
                and mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))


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


def launcher_env(env: dict, pid: int | None = None) -> dict:
    """``env`` with the launcher's pid (default: this process) named for the nodes it starts."""
    env = dict(env)
    env[LAUNCHER_PID] = str(os.getpid() if pid is None else pid)
    return env


# ----------------------------------------------------------------------- signals and parents
@contextlib.contextmanager
def stop_signals_held():
    """Block :data:`STOP_SIGNALS` in the calling thread for the block (a no-op where the platform
    has no ``pthread_sigmask``).

    A process started inside inherits the blocked mask through ``exec``: a stop signal sent to a
    node while Python is still importing stays pending instead of raising ``KeyboardInterrupt``
    in an import (a traceback in the node's log) or killing it before it can close anything.
    :func:`run_node` unblocks them once its own handlers are in, and the pending signal then
    stops the node cleanly. A signal for this process itself that comes inside the block is
    delivered when it ends.
    """
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _gone(pid: int) -> bool:
    """True if no process ``pid`` runs (a zombie, dead but not yet reaped, counts as gone)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            return fh.read().rpartition(")")[2].split()[0] == "Z"
    except (OSError, IndexError):
        return False


class LauncherGone(NodeError):
    """The launcher named by :data:`LAUNCHER_PID` exited before the node started."""


def watched_parent(environ: Mapping[str, str] | None = None) -> int | None:
    """The parent pid whose change ends this node (:func:`run_node` compares ``os.getppid()``
    with it every :data:`WATCH_PERIOD` s), or None for no watch.

    * ``DELAY_VICSEK_LAUNCHER_PID`` unset or empty: the parent the node has now (none if that is
      already pid 1).
    * set to a pid (``delay-vicsek demo`` and launch/demo.launch.py set their own): that
      launcher. If it is not the parent any more, the node was orphaned while it started:
      :class:`LauncherGone`. If it still runs but is not the parent (a launch prefix in
      between), the parent is watched.
    * ``0``: no watch — a node that should outlive the process that started it (``nohup``,
      a detached service).
    """
    env = os.environ if environ is None else environ
    text = env.get(LAUNCHER_PID, "").strip()
    parent = os.getppid()
    if not text:
        return parent if parent != 1 else None
    try:
        pid = int(text)
    except ValueError:
        pid = -1
    if pid < 0:
        raise NodeError(f"{LAUNCHER_PID}={text!r} must be a process id (0: do not watch)")
    if pid == 0:
        return None
    if parent == pid:
        return pid
    if parent == 1 or _gone(pid):
        raise LauncherGone(f"the launcher (pid {pid}) exited before this node started")
    return parent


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


def wait_delivered(publishers, seconds: float) -> bool:
    """Wait, at most ``seconds`` in all, until every matched reliable subscription has
    acknowledged every message of ``publishers`` (DDS: the message is in the subscriber's queue,
    which keeps it when this process is gone); a node calls it in its ``shutdown``, since an
    exiting process takes what it has not delivered with it. Returns whether all were."""
    import time

    from rclpy.duration import Duration

    t_end = time.monotonic() + seconds
    delivered = True
    for pub in publishers:
        left = t_end - time.monotonic()
        if left <= 0:
            return False
        delivered = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and delivered
    return delivered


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

    SIGINT, SIGTERM and SIGHUP (unless SIGHUP is ignored, as under ``nohup``) end the spin
    between callbacks (never inside one): rclpy's own signal handlers are not installed (they
    would shut the context down at once), ours completes a future the executor spins on. The
    handlers go in first, before rcl and the node are built; a stop signal that came earlier
    (held by :func:`stop_signals_held` in the launcher) is taken then, and the node exits before
    it is built. The node also stops when its parent exits (:func:`watched_parent`, checked by
    the idle timer): a node never outlives its launcher. The node then finishes its work in
    ``shutdown(executor)`` (the recorder drains and closes its bag, the analyzer waits until its
    last outputs are acknowledged) before ``destroy_node`` and ``rclpy.try_shutdown``. A node
    calls :func:`request_exit` to end by itself. Returns the exit status: 0, 1 if the launcher
    was gone before the node started, 2 for bad parameters or arguments, or the node's
    ``exit_status``.
    """
    from rclpy.task import Future

    stop = Future()

    def on_signal(signum, frame):   # noqa: ARG001 - runs between callbacks, in the main thread
        if not stop.done():
            stop.set_result(signal.Signals(signum).name)

    saved = {}
    for signum in STOP_SIGNALS:
        if signum == signal.SIGHUP and signal.getsignal(signum) == signal.SIG_IGN:
            continue
        saved[signum] = signal.signal(signum, on_signal)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    try:
        return _run(factory, args, stop)
    finally:
        for signum, previous in saved.items():
            signal.signal(signum, previous if previous is not None else signal.SIG_DFL)


def _run(factory, args, stop) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    args = list(sys.argv if args is None else args)
    ensure_localhost_default()
    keep_freed_memory()
    try:
        check_ros_args(args)
        parent = watched_parent()
    except LauncherGone as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        return 1
    except NodeError as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        return 2
    if stop.done():
        print(f"stopped by {stop.result()} before the node started", file=sys.stderr, flush=True)
        return 0
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:   # noqa: BLE001 - rcl's argument errors: one line, not a traceback
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"error: ROS arguments rejected: {first}", file=sys.stderr, flush=True)
        return 2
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

        def idle():
            # a Python signal handler only runs when the main thread executes Python code: this
            # timer gives it the chance while the C++ executor waits; it also watches the parent
            if parent is not None and not stop.done() and os.getppid() != parent:
                node.get_logger().warning(f"parent process {parent} exited: shutting down")
                stop.set_result("parent exited")

        # (steady: it must run whatever ROS time does)
        node.create_timer(WATCH_PERIOD, idle, clock=node.steady_clock)
        executor.add_node(node)
        # (a timeout is needed: the Jazzy EventsExecutor's spin_until_future_complete without
        # one never runs the node's timers)
        while rclpy.ok() and not stop.done() and not getattr(node, "done", False):
            executor.spin_until_future_complete(stop, timeout_sec=1.0)
        if hasattr(node, "shutdown"):
            node.shutdown(executor)
        if getattr(node, "prof", None) is not None:
            node.prof.write()
        status = int(getattr(node, "exit_status", 0))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
