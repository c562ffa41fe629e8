"""Where a benchmark records its figures: ``benchmarks/results/NAME`` (JSON, one key per line,
a newline at the end), and the machine's load around a measurement (the machine is shared: a
figure comes with the load it was taken under)."""
from __future__ import annotations

import json
import os

RESULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")


def results_path(name: str) -> str:
    """The path of ``benchmarks/results/NAME``."""
    return os.path.join(RESULTS, name)


def write_results(name: str, doc) -> str:
    """Write ``doc`` to ``benchmarks/results/NAME`` (the directory made if needed); returns the
    path."""
    path = results_path(name)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(doc, fh, indent=1, ensure_ascii=False)
        fh.write("\n")
    return path


def load_average() -> list[float]:
    """The 1, 5 and 15 minute load averages, rounded to 0.01."""
    return [round(x, 2) for x in os.getloadavg()]


def machine() -> dict:
    """The CPU model, its logical cores and the vector width the engine's SIMD kernels use
    (lanes of 64-bit floats: 8 = AVX-512, 4 = AVX2)."""
    model = ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        import platform
        model = platform.processor()
    from delay_vicsek_ros.engine.neighbours.metric_simd import LANES
    return {"cpu": model, "cores": os.cpu_count(), "simd_lanes": LANES,
            "vector_bits": 64 * LANES}
