"""Where a benchmark records its figures: ``benchmarks/results/NAME`` (JSON, one key per line,
a newline at the end), with the machine it ran on and the machine's load around a measurement.

The CPU under these machines changes between sessions (AVX2 or AVX-512, and the engine's speed
differs by ~1.7x between them), so every recorded document carries a ``machine`` entry: the CPU
model, the vector width the engine compiles for, the core count and the load average. Compare
figures only within one machine.

``DELAY_VICSEK_BENCH_OUT=PATH`` sends the document to PATH instead (``benchmarks/compare.py``
collects the figures of one run that way).
"""
from __future__ import annotations

import json
import os

RESULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")

#: environment variable naming the file a benchmark writes its document to instead of results/
OUT_ENV = "DELAY_VICSEK_BENCH_OUT"


def results_path(name: str) -> str:
    """The path of ``benchmarks/results/NAME``."""
    return os.path.join(RESULTS, name)


def load_average() -> list[float]:
    """The 1, 5 and 15 minute load averages, rounded to 0.01."""
    return [round(x, 2) for x in os.getloadavg()]


def machine() -> dict:
    """The CPU model, the SIMD width the engine's kernels use (512 with AVX-512F, else 256 with
    AVX2), the number of cores and the load average."""
    model, flags = "unknown", set()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                key, _, value = line.partition(":")
                key = key.strip()
                if key == "model name" and model == "unknown":
                    model = value.strip()
                elif key == "flags" and not flags:
                    flags = set(value.split())
    except OSError:
        pass
    width = 512 if "avx512f" in flags else 256 if "avx2" in flags else 128
    return {"cpu_model": model, "vector_width_bits": width,
            "avx512f": "avx512f" in flags, "cores": os.cpu_count(),
            "load_average": load_average()}


def write_results(name: str, doc) -> str:
    """Write ``doc`` (a dict gets the :func:`machine` entry) to ``benchmarks/results/NAME``, or
    to ``$DELAY_VICSEK_BENCH_OUT``; returns the path."""
    if isinstance(doc, dict):
        doc = {**doc, "machine": machine()}
    path = os.environ.get(OUT_ENV) or results_path(name)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(doc, fh, indent=1, ensure_ascii=False)
        fh.write("\n")
    return path
