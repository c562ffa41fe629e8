"""Vicsek dynamics part (Eq. 1-3, 15): registration, compiled and numpy implementations.

    h_i(t+1) = T_{b_i} R_{ξ_i}[(h_i(t) + S̃_i) / |h_i(t) + S̃_i|],   r_i(t+1) = r_i(t) + v0 h_i(t+1)

(driven leaders: h_i(t+1) = T_{b_i} h_i(t)). The noise stream draws N uniforms u per step,
ξ_i = η (2 u_i − 1). The kernels are in :mod:`.vicsek_kernel`.
"""
from __future__ import annotations

import numpy as np

from ..brute import vicsek_update_brute
from ..parts import DYNAMICS, DynamicsPart
from ..workspace import kernel_box
from .vicsek_kernel import vicsek_update

__all__ = ["VicsekDynamics", "VicsekOracle"]


class VicsekDynamics:
    """The compiled Vicsek update (the dynamics-part contract, see :class:`..parts.DynamicsPart`)."""

    def __init__(self, params, n: int):
        self.speed = float(params.speed)
        self.periodic = bool(params.periodic)
        self.box = kernel_box(params)
        self._u = np.empty(n)
        self._C, self._S = np.empty(n), np.empty(n)

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return rng.random(out=self._u)

    def start(self, positions: np.ndarray, headings: np.ndarray) -> None:
        pass

    def step(self, cur_pos, cur_head, sums, noise, eta, driven, rotation, out_pos, out_head):
        vicsek_update(cur_pos, cur_head, sums, noise, eta, driven, rotation, self.speed,
                      self.box, self.periodic, self._C, self._S, out_pos, out_head)

    def copy(self) -> "VicsekDynamics":
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new._u, new._C, new._S = (np.empty_like(a) for a in (self._u, self._C, self._S))
        return new

    def extra(self) -> dict:
        return {}


class VicsekOracle(VicsekDynamics):
    """The same update in plain numpy (:func:`..brute.vicsek_update_brute`)."""

    def step(self, cur_pos, cur_head, sums, noise, eta, driven, rotation, out_pos, out_head):
        p, h = vicsek_update_brute(cur_pos, cur_head, sums, (-1.0 + 2.0 * noise) * eta, driven,
                                   rotation, self.speed, self.box, self.periodic)
        out_pos[...] = p
        out_head[...] = h


DYNAMICS.register(DynamicsPart(
    "vicsek", "h(t+1) = T_b R_η[h(t) + S, normalised], Eq. 1", VicsekDynamics, VicsekOracle))
