"""Long verification runs behind the numbers in NOTES.md (not part of the unit tests).

    python -m delay_vicsek_ros.theory.verification [--quick] [--figure fig9.png]

Prints markdown tables: exact vs simulated ⟨κ⟩ and Var κ of the mean-field model for
N ∈ {2, 5, 30, 1000}, τ ∈ {0, 1, 2, 5, 10, 20} (with the paper's formulas alongside), the
a τ/(τ+b) fits, and spin-wave branch properties.
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np

from . import dispersion as dsp
from . import mean_field as mf
from .mean_field_simulation import curvature_statistics
from .saturation import fit_saturation
from .analytical_model import analytical_model
from .plotting import plot_analytical_model


def mean_field_table(ns=(2, 5, 30, 1000), taus=(0, 1, 2, 5, 10, 20), *, blocks: int = 400,
                     realizations: int = 8, noise: float = 0.1, seed: int = 2024) -> str:
    rows = ["| N | τ | ⟨κ⟩ exact | ⟨κ⟩ sim ± SE | z | ⟨κ⟩ paper | z paper | Var exact | "
            "Var sim ± SE | z | Var paper (limit) | Var paper (reg.) | blocks | s |",
            "|" + "---|" * 14]
    rng = np.random.default_rng(seed)
    for n in ns:
        phi = 3.0 if n >= 1000 else 0.5
        for tau in taus:
            trel = mf.relaxation_time(n, tau)
            steps = max(4_000_000 // realizations,
                        int(math.ceil(blocks * 10 * trel / realizations)))
            t0 = time.perf_counter()
            st = curvature_statistics(n, tau, phi, noise, steps, rng,
                                      realizations=realizations, batches=64)
            dt = time.perf_counter() - t0
            m, v = mf.curvature_mean(n, tau, phi), mf.curvature_variance(n, tau, noise)
            mp = mf.paper_curvature_mean(n, tau, phi)
            vp = mf.paper_curvature_variance(n, tau, noise)
            vr = mf.paper_curvature_variance(n, tau, noise, reading="regularised")
            rows.append(
                f"| {n} | {tau} | {m:.6g} | {st.mean:.6g} ± {st.mean_stderr:.2g} | "
                f"{(st.mean - m) / st.mean_stderr:+.2f} | {mp:.6g} | "
                f"{(st.mean - mp) / st.mean_stderr:+.1f} | {v:.6g} | "
                f"{st.variance:.6g} ± {st.variance_stderr:.2g} | "
                f"{(st.variance - v) / st.variance_stderr:+.2f} | {vp:.6g} | {vr:.6g} | "
                f"{st.n_blocks} | {dt:.1f} |")
    return "\n".join(rows)


def fit_table() -> str:
    taus = np.arange(21)
    out = ["| N | η | a | b | N⟨ξ̂²⟩ | N/(N−1) |", "|---|---|---|---|---|---|"]
    for n, eta in [(1000, 0.1), (100, 0.1), (30, 0.1), (11, 0.1), (11, 0.2363), (2, 0.1)]:
        var = [mf.curvature_variance(n, int(t), eta) for t in taus]
        f = fit_saturation(taus, var)
        out.append(f"| {n} | {eta:g} | {f.a:.4g} ± {f.a_error:.1g} | "
                   f"{f.b:.4g} ± {f.b_error:.1g} | {n * mf.noise_variance(n, eta):.4g} | "
                   f"{n / (n - 1):.4g} |")
    return "\n".join(out)


def dispersion_table() -> str:
    out = ["| J̃ | ω₀ slope D/(Jn_c a²/η̃) | ω₁(0)·τ | Q₁ = |Re ω₁/Im ω₁| at k=0 | "
           "Re v_g(n=−1, ka=0.3)·τ/a | Im v_g(n=−1, ka=0.3)·τ/a | k_c a |",
           "|---|---|---|---|---|---|---|"]
    for jt in (0.1, 0.5, 1.0, 5.0, 20.0):
        p = dsp.SpinWaveParams(delay=jt)               # J = n_c = η̃ = a = 1: J̃ = τ
        w1 = dsp.dispersion_relation(np.array([0.0]), p, 1)[0]
        vg = dsp.group_velocity(np.array([0.3]), p, -1)[0] * p.delay / p.spacing
        out.append(f"| {jt:g} | {dsp.effective_diffusivity(p) / p.rate:.4g} | "
                   f"{w1 * p.delay:.4f} | {abs(w1.real / w1.imag):.3g} | {vg.real:.3g} | "
                   f"{vg.imag:.3g} | {dsp.critical_wavenumber(p) * p.spacing:.4g} |")
    return "\n".join(out)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer blocks (faster, noisier)")
    ap.add_argument("--figure", default=None, help="also write the Fig. 9 PNG to this path")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    print(mean_field_table(blocks=40 if args.quick else 400))
    print()
    print(fit_table())
    print()
    print(dispersion_table())
    if args.figure:
        res = analytical_model(np.random.default_rng(9), n_particles=1000, turn_angle=3.0,
                               noise=0.1, steps=5_000_000 if not args.quick else 500_000,
                               realizations=8)
        print(f"\nFig. 9 fit to the simulation: a = {res.fit_simulation.a:.4g}, "
              f"b = {res.fit_simulation.b:.4g}; to the exact curve: a = {res.fit_exact.a:.4g},"
              f" b = {res.fit_exact.b:.4g}")
        print(plot_analytical_model(res, args.figure))
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
