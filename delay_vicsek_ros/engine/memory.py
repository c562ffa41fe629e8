"""Memory a run needs, estimated before anything is allocated (ROS-free).

A run's memory is dominated by arrays whose sizes follow from N and τ alone:

* the delay ring buffer: positions and headings of the last τ+1 steps, 2 × (τ+1, N, 2) float64
  = (τ+1)·N·4 doubles; :func:`~.simulation.initial_state` writes the straight-motion history
  into it slot by slot (a few (N, 2) temporaries);
* the kernel's workspace (:func:`~.kernel.workspace`) for a grid of at most ``cap`` = max(4N, 64)
  cells, the noise draws of one compiled call (at most ``Simulation._BATCH`` particle-steps, at
  least one step) and the per-step arrays (noise, spare output, leader controls);
* when frames are recorded (a bag, a live publisher): one PoseArray frame is held about four
  times at once (the CDR bytes, the chunk buffer of the MCAP writer, the finished chunk while it
  is written, and the encoder's temporaries), 56 bytes per particle each.

:func:`estimate_run_memory` returns the breakdown; :func:`check_run_memory` compares it with the
machine's available memory (``MemAvailable`` in ``/proc/meminfo``) and raises
:class:`InsufficientMemory` — a one-line error with both figures — before a single large array
exists. The CLI (``run``, ``reproduce``), the batch API and the nodes call it.
"""
from __future__ import annotations

from typing import NamedTuple

from .schema import ParameterError, SimParams

__all__ = ["MemoryEstimate", "InsufficientMemory", "estimate_run_memory", "workspace_bytes",
           "available_memory", "check_run_memory", "format_bytes", "variant_bytes"]

#: bytes of one pose in a PoseArray's CDR (Point x, y, z + Quaternion x, y, z, w)
POSE_BYTES = 56
#: copies of one frame alive at once while it is encoded and written (see the module docstring)
FRAME_COPIES = 4
#: Python, numpy, numba and the compiled kernels themselves (measured: 170 MiB resident, 205 MiB with the plot)
BASE_BYTES = 256 * 2**20


class InsufficientMemory(ParameterError):
    """The run would need more memory than the machine has available."""


class MemoryEstimate(NamedTuple):
    """Bytes a run needs, by part; ``total`` is the peak."""

    history: int      # the delay ring buffer, 32 (τ+1) N
    initial: int      # the straight-motion history while the ring is built (freed after)
    workspace: int    # kernel scratch arrays, noise draws, per-step arrays
    frames: int       # a recorded frame in flight (0 if nothing is recorded)
    base: int         # interpreter and libraries
    variant: int = 0  # a model variant's arrays: the ring of neighbour sums, its parts' scratch

    @property
    def total(self) -> int:
        steady = self.history + self.workspace + self.frames + self.variant
        return self.base + max(steady, self.history + self.initial)

    def describe(self) -> str:
        twice = (self.history + self.initial
                 > self.history + self.workspace + self.frames + self.variant)
        return (f"{format_bytes(self.total)} (delay ring buffer (τ+1)·N·4 doubles "
                f"{format_bytes(self.history)}"
                + (", about twice while the initial state is built" if twice else "")
                + f", kernel workspace {format_bytes(self.workspace)}"
                + (f", frames {format_bytes(self.frames)}" if self.frames else "")
                + (f", model variant {format_bytes(self.variant)}" if self.variant else "")
                + f", base {format_bytes(self.base)})")


def format_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.2f} {unit}"
        n /= 1024
    raise AssertionError("unreachable")  # pragma: no cover


def workspace_bytes(n: int, cap: int) -> int:
    """Bytes of the arrays of ``workspace.make_workspace(n, cap)`` without allocating them (the same shapes; a test
    compares the two)."""
    from .workspace import cells_bound, rows_bound

    cells = cells_bound(cap)
    rows = rows_bound(n)
    return 4 * n + 2 * 4 * cells + rows * 4 * 8 + rows * 2 * 8 + n * 2 * 8 + 2 * 8 * n


def variant_bytes(params: SimParams) -> int:
    """Bytes of the arrays a model variant adds (:mod:`.composed`; 0 on the paper's path): the
    ring of past neighbour sums — max τ_i + 1 steps for per-particle delays, K + 1 lags for a
    kernel read over the ring, the filter stages of a recursive kernel —, the per-step (N, 2)
    scratch, and what its neighbour and dynamics parts declare (``memory``: e.g. the k-nearest
    lists of topological neighbours, the spins)."""
    from .composed import is_paper_path

    if is_paper_path(params):
        return 0
    from .delays.kernels import kernel_recursion, kernel_weights
    from .parts import DELAY_DISTRIBUTIONS, DYNAMICS, NEIGHBOURS

    n = params.n_particles
    rec = kernel_recursion(params)
    weights = None if rec is not None else kernel_weights(params)
    if rec is not None:
        depth = 1 + rec[1]
    elif weights is not None:
        depth = len(weights)
    else:
        depth = DELAY_DISTRIBUTIONS[params.delay_distribution].max_delay(params) + 1
    total = (depth + 4) * n * 2 * 8 + 2 * n * 8          # sums ring, scratch, weights, lags
    return (total + NEIGHBOURS[params.neighbours].memory(params)
            + DYNAMICS[params.dynamics].memory(params))


def estimate_run_memory(params: SimParams, *, record: bool = True) -> MemoryEstimate:
    """Peak memory of a run of ``params`` (``record``: frames are encoded to CDR / a bag)."""
    from .simulation import Simulation
    from .workspace import grid_cap

    n, depth = params.n_particles, params.delay + 1
    history = 2 * depth * n * 2 * 8
    cap = grid_cap(n)
    noise_steps = max(1, Simulation._BATCH // n)
    per_step = 8 * n + 2 * n * 2 * 8 + 9 * n      # noise draws, spare output, leader controls
    work = workspace_bytes(n, cap) + 8 * noise_steps * n + per_step
    frames = FRAME_COPIES * POSE_BYTES * n if record else 0
    # the straight-motion history is written into the ring slot by slot: the temporaries of
    # one slot (the position and its wrap-around masks: a few (N, 2) arrays)
    initial = 8 * n * 2 * 8
    return MemoryEstimate(history, initial, work, frames, BASE_BYTES, variant_bytes(params))


def available_memory() -> int | None:
    """``MemAvailable`` of ``/proc/meminfo`` in bytes (None where there is no such file)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def check_run_memory(params: SimParams, *, record: bool = True, copies: int = 1,
                     available: int | None = None) -> MemoryEstimate:
    """Raise :class:`InsufficientMemory` if ``copies`` runs of ``params`` at once (worker
    processes) would need more than the available memory; return the estimate otherwise.

    ``available``: bytes to compare with (default: :func:`available_memory`; if the machine does
    not say, nothing is refused).
    """
    est = estimate_run_memory(params, record=record)
    avail = available_memory() if available is None else available
    need = est.total * copies
    if avail is not None and need > avail:
        jobs = f"{copies} runs at once x " if copies > 1 else ""
        raise InsufficientMemory(
            f"not enough memory for N = {params.n_particles}, delay = {params.delay}: the run "
            f"needs {jobs}{est.describe()}, the machine has {format_bytes(avail)} available; "
            f"reduce n_particles or delay")
    return est
