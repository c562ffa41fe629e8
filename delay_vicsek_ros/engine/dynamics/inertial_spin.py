"""Inertial spin model in 2D (Cavagna et al., J. Stat. Phys. 158, 601 (2015); Attanasi et al.,
Nat. Phys. 10, 691 (2014)) as a dynamics part, optionally delayed like the Vicsek model.

    dθ_i/dt = s_i / χ
    ds_i/dt = J Σ_j n_ij sin(θ_j(t−τ) − θ_i(t)) − (η_f/χ) s_i + ξ_i
    ⟨ξ_i(t) ξ_j(t')⟩ = 2 η_f T δ_ij δ(t−t')
    dr_i/dt = v0 (cos θ_i, sin θ_i)

s_i is the spin (the generator of rotations of the velocity), χ the inertia, J the alignment
coupling, η_f the friction, T the temperature. In 2D the spin is a scalar (the z-component).
The alignment torque is the neighbour part's sum through a cross product,

    F_i = Σ_j n_ij sin(θ_j − θ_i) = h_i(t) × S̃_i     (z-component; S̃_i = Σ_j n_ij h_j(t−τ)),

so every neighbour part (metric, topological) and delay part plugs in unchanged. The particle's
own heading is undelayed, its neighbours' positions and headings are those of τ steps ago.

**Time.** One engine step is dt = ``spin_time_step`` model time units; ``delay`` τ stays in
steps (a delay time τ·dt); positions advance by v0·dt per step (``speed`` v0 per unit time).

**Integration scheme** (first order in dt; exact for the friction and the noise):

    s(t+dt) = e^{−γ dt} s(t) + (1 − e^{−γ dt})/γ · J F_i(t) + sqrt(χ T (1 − e^{−2γ dt})) ζ_i
    θ(t+dt) = θ(t) + dt s(t+dt)/χ + b_i
    r(t+dt) = r(t) + v0 dt (cos θ(t+dt), sin θ(t+dt))

with γ = η_f/χ, ζ_i standard normal (the seed's noise stream draws N of them every step,
whatever T is: numpy's ``standard_normal``, drawn by numba's port, :mod:`..normals`),
(1 − e^{−γ dt})/γ := dt at γ = 0, and b_i the leader rotation. The spin step is the exact
solution of ds = (J F − γ s) dt + sqrt(2 η_f T) dW with F held over the step (an
Ornstein-Uhlenbeck step: the stationary ⟨s²⟩ = χ T for J = 0 at any dt, and no stiffness limit
for large friction), the angle step uses the new spin (semi-implicit / symplectic Euler):

* η_f = T = 0: symplectic Euler for χ θ̈ = J F; Σ s_i changes by dt J Σ_i F_i = 0 for a
  symmetric undelayed n_ij (conserved to rounding);
* γ dt ≫ 1 (overdamped): s → χ J F/η_f, θ(t+dt) = θ + dt (J/η_f) F — the Euler step of the
  overdamped alignment dynamics; linearised it is the Vicsek update when dt J/η_f = 1/(1 + n_i).

Linear stability of the undamped scheme on a lattice needs dt² J λ_max/χ < 4 (λ_max ≤ 2 n_max,
the largest eigenvalue of the graph Laplacian); the spin-wave speed is derived in
``theory/NOTES.md`` (section 9) and implemented in :mod:`delay_vicsek_ros.theory.inertial_spin`.

**Leader rules.** Driven leaders (turn, hold) ignore interaction and noise: θ(t+dt) = θ + b and
s = χ b/dt (the spin that turns by b per step; 0 for hold). Bias adds b after the update
(Eq. 15's T_φ); kick rotates h(t) in place (the spin is kept). The Vicsek noise η is not used
(the noise is T): ``noise`` must be 0.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ...spec import Field, ParameterError, Spec
from ..brute import inertial_spin_update_brute
from ..normals import standard_normal_into
from ..parts import DYNAMICS, DynamicsPart
from ..simd import prefer_wide_vectors
from ..geometry import wrap_coordinate
from ..workspace import kernel_box
from .vicsek_kernel import SINCOS_RANGE, fast_sincos, store_moved

__all__ = ["inertial_spin_update", "InertialSpinDynamics", "InertialSpinOracle",
           "spin_coefficients", "FIELDS"]

NAME = "inertial_spin"

FIELDS = (
    Field("inertia", 1.0, Spec("χ", "inertia of the spin (dynamics = inertial_spin)",
                               "", low=0.0, high=1e6, low_open=True)),
    Field("coupling", 1.0, Spec("J", "alignment coupling (dynamics = inertial_spin)", "χ/time²",
                                low=0.0, high=1e6)),
    Field("friction", 1.0, Spec("η_f", "spin friction (dynamics = inertial_spin)", "χ/time",
                                low=0.0, high=1e6)),
    Field("temperature", 0.0, Spec("T", "temperature of the spin noise, ⟨ξξ⟩ = 2 η_f T "
                                   "(dynamics = inertial_spin)", "χ/time²", low=0.0, high=1e6)),
    Field("spin_time_step", 0.1, Spec("dt", "model time of one step (dynamics = "
                                      "inertial_spin); delays stay in steps", "time",
                                      low=0.0, high=1e3, low_open=True)),
)
_DEFAULTS = {f.name: f.default for f in FIELDS}


def _check(p) -> None:
    if p.dynamics != NAME:
        changed = [k for k, v in _DEFAULTS.items() if getattr(p, k) != v]
        if changed:
            k = changed[0]
            raise ParameterError(f"parameter '{k}' = {getattr(p, k)!r} is set but dynamics = "
                                 f"{p.dynamics!r}: it applies to dynamics = '{NAME}' only "
                                 f"(default {_DEFAULTS[k]!r})")
        return
    if p.noise != 0.0:
        raise ParameterError(f"parameter 'noise' = {p.noise!r} with dynamics = '{NAME}': its "
                             "noise is 'temperature' T, valid range for noise [0, 0]")


def spin_coefficients(time_step: float, inertia: float, friction: float, temperature: float
                      ) -> tuple[float, float, float]:
    """(decay, gain, noise_sd) of the spin step: e^{−γ dt}, (1 − e^{−γ dt})/γ (dt at γ = 0)
    and sqrt(χ T (1 − e^{−2γ dt})), γ = η_f/χ (expm1: accurate for small γ dt)."""
    gamma = friction / inertia
    decay = math.exp(-gamma * time_step)
    gain = time_step if gamma == 0.0 else -math.expm1(-gamma * time_step) / gamma
    sd = math.sqrt(-inertia * temperature * math.expm1(-2.0 * gamma * time_step))
    return decay, gain, sd


@njit(cache=True, error_model="numpy")
def inertial_spin_update(cur_pos, cur_head, spin, sums, normal, driven, rotation, speed, dt,
                         inertia, coupling, decay, gain, noise_sd, box, periodic, C, S, out_pos,
                         out_head):
    """One step of the scheme above: ``spin`` (N,) s(t) → s(t+dt) in place; writes h(t+dt),
    r(t+dt) into ``out_head``, ``out_pos`` (N,2). ``sums`` (N,2) = S̃_i, ``normal`` (N,)
    standard normal draws, ``driven`` (N,) bool, ``rotation`` (N,) b_i rad; (decay, gain,
    noise_sd) from :func:`spin_coefficients`; ``C``, ``S`` (N,) scratch (cos, sin of the turns).
    Periodic positions are wrapped into [0, L).

    Two branch-free loops over flat views (selects instead of ifs), so that LLVM vectorizes
    them: the spins and the cos/sin of the turns, then the rotation and the move. Turns beyond
    SINCOS_RANGE and positions more than a box away are redone in a second pass. Compiled with
    numpy's error model: Python's check for a division by zero (a branch to an exception per
    element, e.g. in 1/|h|) keeps LLVM from vectorizing either loop (3x slower); no divisor
    here can be 0 (χ, dt > 0 by the schema, |R h| = 1) and the arithmetic is the same. Both
    loops with 512-bit vectors where the CPU has them (:mod:`..simd`).
    """
    prefer_wide_vectors()
    n = cur_pos.shape[0]
    ch = cur_head.reshape(2 * n)
    g = sums.reshape(2 * n)
    dr = driven.view(np.uint8)
    kick = gain * coupling
    inv_inertia = 1.0 / inertia
    wide = 0
    for i in range(n):
        b = rotation[i]
        free = dr[i] == 0
        torque = ch[2 * i] * g[2 * i + 1] - ch[2 * i + 1] * g[2 * i]   # Σ_j sin(θ_j − θ_i)
        s_free = decay * spin[i] + kick * torque + noise_sd * normal[i]
        spin[i] = s_free if free else inertia * b / dt
        turn = dt * s_free * inv_inertia + b if free else b
        c, sn = fast_sincos(turn)
        C[i] = c
        S[i] = sn
        wide += 0 if abs(turn) < SINCOS_RANGE else 1
    cp = cur_pos.reshape(2 * n)
    op = out_pos.reshape(2 * n)
    oh = out_head.reshape(2 * n)
    step = speed * dt
    for i in range(n):
        hx = ch[2 * i]
        hy = ch[2 * i + 1]
        c = C[i]
        sn = S[i]
        nx = c * hx - sn * hy
        ny = sn * hx + c * hy
        inv = 1.0 / math.sqrt(nx * nx + ny * ny)              # keep |h| = 1 against rounding
        nx *= inv
        ny *= inv
        wide += store_moved(op, oh, cp, i, nx, ny, step, box, periodic)
    if wide:
        _second_pass(cur_pos, cur_head, spin, driven, rotation, step, dt, inertia, box,
                     periodic, out_pos, out_head)


@njit(cache=True)
def _second_pass(cur_pos, cur_head, spin, driven, rotation, step, dt, inertia, box, periodic,
                 out_pos, out_head):
    """Redo, with libm and a full wrap, the particles whose turn is beyond SINCOS_RANGE or whose
    position left the box by more than one side (the spins are already updated)."""
    for i in range(cur_pos.shape[0]):
        turn = rotation[i] if driven[i] else dt * spin[i] * (1.0 / inertia) + rotation[i]
        if not abs(turn) < SINCOS_RANGE:
            c, sn = math.cos(turn), math.sin(turn)
            hx, hy = cur_head[i, 0], cur_head[i, 1]
            nx, ny = c * hx - sn * hy, sn * hx + c * hy
            inv = 1.0 / math.sqrt(nx * nx + ny * ny)
            out_head[i, 0], out_head[i, 1] = nx * inv, ny * inv
            out_pos[i, 0] = cur_pos[i, 0] + step * out_head[i, 0]
            out_pos[i, 1] = cur_pos[i, 1] + step * out_head[i, 1]
        if periodic:
            for d in range(2):
                if not (0.0 <= out_pos[i, d] < box):
                    out_pos[i, d] = wrap_coordinate(out_pos[i, d], box)


class InertialSpinDynamics:
    """The compiled inertial spin update (the contract of :class:`..parts.DynamicsPart`).

    ``spins`` (N,): s_i(t), 0 at t = 0 (set by :meth:`start`).
    """

    def __init__(self, params, n: int):
        self.speed = float(params.speed)
        self.periodic = bool(params.periodic)
        self.box = kernel_box(params)
        self.dt = float(params.spin_time_step)
        self.inertia = float(params.inertia)
        self.coupling = float(params.coupling)
        self.friction = float(params.friction)
        self.temperature = float(params.temperature)
        self.decay, self.gain, self.noise_sd = spin_coefficients(
            self.dt, self.inertia, self.friction, self.temperature)
        self.spins = np.zeros(n)
        self._z = np.empty(n)
        self._C, self._S = np.empty(n), np.empty(n)

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return standard_normal_into(rng, self._z)     # = rng.standard_normal(out=self._z)

    def start(self, positions: np.ndarray, headings: np.ndarray) -> None:
        self.spins[:] = 0.0

    def step(self, cur_pos, cur_head, sums, noise, eta, driven, rotation, out_pos, out_head):
        inertial_spin_update(cur_pos, cur_head, self.spins, sums, noise, driven, rotation,
                             self.speed, self.dt, self.inertia, self.coupling, self.decay,
                             self.gain, self.noise_sd, self.box, self.periodic, self._C,
                             self._S, out_pos, out_head)

    def copy(self) -> "InertialSpinDynamics":
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.spins = self.spins.copy()
        new._z, new._C, new._S = (np.empty_like(a) for a in (self._z, self._C, self._S))
        return new

    def extra(self) -> dict:
        return {"spins": self.spins}


class InertialSpinOracle(InertialSpinDynamics):
    """The same step in plain numpy with angles (:func:`..brute.inertial_spin_update_brute`);
    the torque |S̃_i| sin(arg S̃_i − θ_i) = Σ_j sin(θ_j − θ_i) for unit headings."""

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return rng.standard_normal(out=self._z)       # numpy's own (the compiled part: numba)

    def step(self, cur_pos, cur_head, sums, noise, eta, driven, rotation, out_pos, out_head):
        theta = np.arctan2(cur_head[:, 1], cur_head[:, 0])
        torque = np.hypot(sums[:, 0], sums[:, 1]) * np.sin(
            np.arctan2(sums[:, 1], sums[:, 0]) - theta)
        p, h, s = inertial_spin_update_brute(
            cur_pos, cur_head, self.spins, torque, noise, driven, rotation, self.speed, self.dt,
            self.inertia, self.coupling, self.friction, self.temperature, self.box,
            self.periodic)
        out_pos[...] = p
        out_head[...] = h
        self.spins[...] = s


DYNAMICS.register(DynamicsPart(
    NAME, "χ dθ/dt = s, ds/dt = J Σ sin(θ_j − θ_i) − (η_f/χ) s + ξ (Cavagna et al. 2015)",
    InertialSpinDynamics, InertialSpinOracle, fields=FIELDS, check=_check,
    step_length=lambda p: float(p.speed) * float(p.spin_time_step),    # v0·dt per step
    memory=lambda p: 4 * p.n_particles * 8))                            # spins, normals
