"""Linear spin waves of the 2D inertial spin model on a static aligned lattice (NOTES.md §9).

Linearised about the aligned state θ_i = 0 (sin x ≈ x), undelayed, on a static lattice with
spacing a and nearest-neighbour coupling,

    χ θ̈_i + η_f θ̇_i = −J Σ_j L_ij θ_j,     L = the graph Laplacian (L_ii = n_i, L_ij = −n_ij).

A plane wave θ_i ∝ exp[i(k·r_i − ωt)] is an eigenvector of L with eigenvalue λ(k); for a square
lattice with its 4 nearest neighbours λ(k) = 2(2 − cos k_x a − cos k_y a), a wave along x:
λ = 2(1 − cos ka) → a²k² (k → 0). Continuum (ka → 0), undamped: θ̈ = c² ∇²θ with the
**spin-wave speed c = a √(J/χ)**; with friction, χω² + iη_f ω = Jλ.

The engine's scheme (``engine/dynamics/inertial_spin.py``) at η_f = T = 0 is symplectic Euler,
θ_{n+1} − 2θ_n + θ_{n−1} = −(dt² J λ/χ) θ_n, so a mode oscillates with

    cos(ω dt) = 1 − dt² J λ / (2χ)      (stable for dt² J λ/χ < 4),

which tends to ω² = Jλ/χ as dt → 0.
"""
from __future__ import annotations

import math

__all__ = ["square_lattice_eigenvalue", "spin_wave_speed", "lattice_frequency",
           "scheme_frequency", "damped_frequency"]


def square_lattice_eigenvalue(kx: float, ky: float, spacing: float) -> float:
    """λ(k) of the Laplacian of a square lattice (4 nearest neighbours), spacing a."""
    return 2.0 * (2.0 - math.cos(kx * spacing) - math.cos(ky * spacing))


def spin_wave_speed(coupling: float, inertia: float, spacing: float) -> float:
    """c = a √(J/χ): the linear (continuum, undamped) spin-wave speed."""
    if inertia <= 0:
        raise ValueError(f"inertia χ = {inertia!r} must be > 0")
    return spacing * math.sqrt(coupling / inertia)


def lattice_frequency(eigenvalue: float, coupling: float, inertia: float) -> float:
    """ω = √(Jλ/χ) of an undamped lattice mode in continuous time."""
    return math.sqrt(coupling * eigenvalue / inertia)


def scheme_frequency(eigenvalue: float, coupling: float, inertia: float,
                     time_step: float) -> float:
    """ω of the same mode under the engine's scheme at η_f = T = 0:
    cos(ω dt) = 1 − dt² J λ/(2χ). Raises if the scheme is unstable for this mode."""
    x = 1.0 - time_step ** 2 * coupling * eigenvalue / (2.0 * inertia)
    if not -1.0 <= x <= 1.0:
        raise ValueError(f"dt² J λ/χ = {time_step ** 2 * coupling * eigenvalue / inertia:g} "
                         "≥ 4: the scheme is unstable for this mode")
    return math.acos(x) / time_step


def damped_frequency(eigenvalue: float, coupling: float, inertia: float,
                     friction: float) -> complex:
    """The root ω = −iγ/2 + √(Jλ/χ − γ²/4) (γ = η_f/χ) of χω² + iη_f ω = Jλ with Re ω ≥ 0:
    the mode propagates (Re ω > 0) iff Jλ/χ > γ²/4, i.e. k above k_c ≈ η_f / (2 a √(χJ))."""
    gamma = friction / inertia
    disc = complex(coupling * eigenvalue / inertia - gamma ** 2 / 4.0)
    return -0.5j * gamma + disc ** 0.5
