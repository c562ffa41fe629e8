"""Watching the flock: movies from bags (``animate``), a live view of a running simulator
(``view``), and the drawing both share (``render``, ``movie``).

matplotlib's Agg canvas draws, PyAV (FFmpeg in a wheel) encodes; nothing here is imported by the
engine, the nodes or the analysis.
"""
