"""Constants of the cell grid shared by the metric kernels and their workspace (a leaf module:
it imports nothing, so :mod:`.workspace` and :mod:`.neighbours.metric_simd` both import it).
"""

#: Rows of a column are ROW_SPLIT times finer than the columns are wide: a chunk's candidates are
#: then rows r0 - ROW_SPLIT .. r1 + ROW_SPLIT, a band only ~R/ROW_SPLIT taller than needed.
ROW_SPLIT = 4

#: The largest SIMD lane count (particles per chunk) the workspace pads for.
MAX_LANES = 16
