"""Batch runs without a ROS graph: engine -> msg_tools CDR -> rosbag2/MCAP bag.

The bag layout is the one the live recorder writes (see README, "Bags"):

* ``/flock/poses`` (geometry_msgs/msg/PoseArray): one message per recorded step, particles in
  index order, orientation = yaw quaternion of the heading, ``header.stamp`` = log time =
  ``step * time_step`` (sim time; never wall time), ``header.frame_id = params.frame_id``.
* ``/flock/provenance`` (std_msgs/msg/String, transient-local, stamped at step 0): JSON with the
  resolved parameters, seed, leader indices, leader commands, the model variant (its parts and
  per-particle draws: ``engine.composed.variant_summary``), package and numpy versions. The same
  JSON is in ``metadata.yaml`` under ``custom_data["delay_vicsek_ros.provenance"]``.
"""
from __future__ import annotations

import json
import os
import queue
import signal
import threading
from typing import Callable, Iterator, NamedTuple

import numpy as np

import msg_tools

from ._version import __version__
from .engine import LeaderCommand, Simulation
from .engine.composed import variant_summary
from .params import SimParams

__all__ = ["POSES_TOPIC", "PROVENANCE_TOPIC", "provenance", "recorded_params", "record_run",
           "RunResult", "RunInterrupted"]

POSES_TOPIC = "/flock/poses"
PROVENANCE_TOPIC = "/flock/provenance"
PROVENANCE_KEY = "delay_vicsek_ros.provenance"


#: parameters the provenance leaves out: how a run is computed, not what (the trajectory is the
#: same bit for bit whatever their value)
UNRECORDED = ("threads",)


def recorded_params(params: SimParams) -> dict:
    """The parameters a provenance records: all but :data:`UNRECORDED`."""
    return {k: v for k, v in params.to_dict().items() if k not in UNRECORDED}


def provenance(params: SimParams, leaders: np.ndarray, commands: list[LeaderCommand],
               source: str = "batch") -> dict:
    """Everything needed to rerun a bag: no wall-clock time, no host names (bags stay
    byte-identical for the same config and seed), nor the settings that change no bit of the
    trajectory (:data:`UNRECORDED`: the same bag for every number of threads)."""
    return {
        "package": "delay_vicsek_ros",
        "version": __version__,
        "numpy": np.__version__,
        "source": source,
        "params": recorded_params(params),
        "seed": params.seed,
        "leaders": [int(i) for i in leaders],
        "variant": variant_summary(params, leaders),
        "commands": [{"rule": c.rule, "angle": c.angle, "step": c.step,
                      "leaders": list(c.leaders)} for c in commands],
        "time_step_ns": params.time_step_ns,
        "stamp": "header.stamp = log_time = step * time_step_ns",
    }


class RunResult(NamedTuple):
    steps: np.ndarray          # (T,) recorded steps
    polarization: np.ndarray   # (T,) Φ at those steps
    bag_path: str
    leaders: np.ndarray        # leader indices
    interrupted: bool          # SIGINT/SIGTERM: the bag holds every frame recorded so far
    signal: int = 0            # the signal that stopped the run (signal.SIGINT, SIGTERM), or 0


class RunInterrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM before the bag was created (nothing was written); ``signum`` says
    which."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


class _StopOnSignal:
    """SIGINT and SIGTERM during a batch run (main thread only).

    While frames are computed (``holding`` False) a signal raises :class:`RunInterrupted` at
    once, between two compiled chunks of steps; while a frame is recorded or the bag is set up
    or closed (``holding`` True) it is only remembered and the loop stops after the frame. So no
    interrupt lands in a write, a frame is recorded whole or not at all, and the bag is closed
    with correct counts and metadata.yaml whichever signal came.
    """

    def __init__(self) -> None:
        self.signum = 0
        self.holding = False
        self.active = threading.current_thread() is threading.main_thread()
        self._saved: dict = {}

    def _handler(self, signum, frame) -> None:
        self.signum = self.signum or signum
        if not self.holding and not _in_compiler(frame):
            raise RunInterrupted(signum)

    def __enter__(self) -> "_StopOnSignal":
        if self.active:
            for signum in (signal.SIGINT, signal.SIGTERM):
                if signal.getsignal(signum) == signal.SIG_IGN:
                    continue    # ignored (e.g. SIGINT of a background job): stays ignored
                self._saved[signum] = signal.signal(signum, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        for signum, previous in self._saved.items():
            signal.signal(signum, previous if previous is not None else signal.SIG_DFL)


def _in_compiler(frame) -> bool:
    """True while numba or llvmlite run (the first frames compile the kernels): an exception
    raised there by a signal handler can land in one of llvmlite's ctypes callbacks, which
    ignores it with a traceback; the signal is then only remembered and the loop stops after
    the frame."""
    while frame is not None:
        name = frame.f_code.co_filename
        if "llvmlite" in name or f"{os.sep}numba{os.sep}" in name:
            return True
        frame = frame.f_back
    return False


#: a frame is computed in a worker thread when its worst case (every particle sees every other
#: one) is at least this many pair tests, about a second; below, a signal waits at most that
#: long, and the thread hand-off per frame (tens of µs, much more on a loaded machine: measured
#: 1.26x the time of a run of 10⁴ particles at load 14) is not paid
WORKER_PAIRS = 1 << 30


def _computed_in_worker(frames: Iterator) -> Iterator:
    """The items of ``frames``, each computed in a worker thread while the main thread waits.

    The compiled kernel releases the GIL, so the main thread's signal handlers run even while
    one long kernel call (a dense flock of 10⁶ particles takes minutes per step) is under way:
    Ctrl-C stops the run at once, and the abandoned step finishes in the (daemon) worker, which
    then ends. The worker computes an item only when asked, so the views it yields stay valid
    until the next one is requested.
    """
    requests: queue.SimpleQueue = queue.SimpleQueue()
    results: queue.SimpleQueue = queue.SimpleQueue()

    def work() -> None:
        while requests.get():
            try:
                results.put((True, next(frames)))
            except BaseException as exc:  # noqa: BLE001 - handed to the main thread
                results.put((False, exc))
                return

    thread = threading.Thread(target=work, name="delay-vicsek-batch", daemon=True)
    thread.start()
    try:
        while True:
            requests.put(True)
            ok, item = results.get()
            if not ok:
                if isinstance(item, StopIteration):
                    return
                raise item
            yield item
    finally:
        requests.put(False)   # the worker ends after the item it may be computing


def record_run(params: SimParams, out: str | os.PathLike, *, overwrite: bool = False,
               on_frame: Callable[[int, np.ndarray, np.ndarray], None] | None = None
               ) -> RunResult:
    """Run ``params.steps`` steps of the scenario and write the bag ``out``.

    ``on_frame(step, positions, headings)`` is called for every recorded frame (views: copy what
    you keep). Returns the recorded steps and Φ(t). Bad input (including a run that needs more
    memory than the machine has available, :func:`engine.memory.check_run_memory`) is rejected
    before the bag is created; an exception while running (a write error such as a full disk
    too: BagError saying so) removes the partial bag. SIGINT
    (Ctrl-C) or SIGTERM closes the bag cleanly with every frame recorded so far (``interrupted``
    is then True, ``signal`` says which, and the provenance records the step); one that comes
    before the bag exists raises :class:`RunInterrupted` and leaves nothing behind.
    """
    from .engine.memory import check_run_memory
    from .observables import polarization

    check_run_memory(params, record=True)
    stop = _StopOnSignal()
    with stop:
        sim = Simulation(params)
        commands = list(sim.pending)
        prov = provenance(params, sim.leaders, commands)
        steps, phis = [], []
        stop.holding = True
        writer = msg_tools.BagWriter(os.fspath(out), overwrite=overwrite)
        frames = sim.iterate(params.steps, params.record_every)
        if stop.active and params.record_every * params.n_particles ** 2 >= WORKER_PAIRS:
            frames = _computed_in_worker(frames)
        try:
            writer.add_topic(POSES_TOPIC, "geometry_msgs/msg/PoseArray", qos="reliable_volatile")
            writer.add_topic(PROVENANCE_TOPIC, "std_msgs/msg/String", qos="transient_local")
            writer.write(PROVENANCE_TOPIC, 0, msg_tools.encode_string(json.dumps(prov,
                                                                                 sort_keys=True)))
            try:
                while not stop.signum:
                    stop.holding = False
                    step, pos, head = next(frames)
                    stop.holding = True
                    writer.write(POSES_TOPIC, params.stamp_ns(step),
                                 msg_tools.encode_pose_array(pos, head, params.stamp_ns(step),
                                                             params.frame_id))
                    steps.append(step)
                    phis.append(float(polarization(head)))
                    if on_frame is not None:
                        on_frame(step, pos, head)
            except StopIteration:
                pass
            except KeyboardInterrupt:
                stop.signum = stop.signum or signal.SIGINT
            stop.holding = True
            if stop.signum:
                prov["interrupted_at_step"] = int(sim.step_index)
                if stop.signum != signal.SIGINT:
                    prov["interrupted_by"] = signal.Signals(stop.signum).name
            writer.set_custom_data(PROVENANCE_KEY, json.dumps(prov, sort_keys=True))
            writer.close()
        except msg_tools.BagError:
            writer.abort()
            if not writer.failed:
                raise
            raise msg_tools.BagError(
                f"cannot write bag '{os.fspath(out)}' ({writer.failure}) after "
                f"{len(steps)} frame(s); the incomplete bag was removed, nothing of the run "
                "was kept") from None
        except BaseException:
            writer.abort()
            raise
        finally:
            frames.close()
    return RunResult(np.asarray(steps, np.int64), np.asarray(phis), os.fspath(out), sim.leaders,
                     bool(stop.signum), int(stop.signum))
