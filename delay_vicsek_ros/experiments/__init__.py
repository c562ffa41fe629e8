"""Offline bag analysis and one-command reproduction of every figure of the paper.

Layers (each usable on its own, none needs ROS):

* :mod:`.summaries` — per-run reduction, frames in / small arrays out; the one code path shared
  by bags (``delay-vicsek analyze``) and engine runs (``reproduce``).
* :mod:`.ensemble` — ensemble analysis of summaries (Φ(t), t_R, decay time, κ statistics,
  signal propagation, maneuver) on top of :mod:`delay_vicsek_ros.analysis`.
* :mod:`.tasks`, :mod:`.runner`, :mod:`.cache` — realizations as tasks: parallel worker
  processes, progress bars, resumable on-disk cache, shared transients for the biased runs.
* :mod:`.figures` — one definition per figure label (runs -> result -> claims table + PNG).
* :mod:`.reproduce`, :mod:`.offline`, :mod:`.commands` — the ``reproduce`` and ``analyze``
  sub-commands and REPRODUCTION.md.
"""
from .reproduce import reproduce, reproduce_figure, write_report
from .summaries import RunSummarizer, summarize

__all__ = ["reproduce", "reproduce_figure", "write_report", "RunSummarizer", "summarize"]
