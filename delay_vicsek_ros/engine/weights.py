"""Influence weights w_j (leadership hierarchies, the paper's outlook, paragraph 2):

    s_i = h_i(t) + Σ_{j≠i} n_ij w_j h_j(t − τ)

The weights scale the summed vectors (the neighbour part sums w_j h_j), so w ≡ 1 (``none``) sums
the headings themselves: bit for bit the plain model. ``leaders``: the leaders of the scenario
(``leader_rule``, ``n_leaders``) weigh ``leader_weight`` = w_L, the others 1. ``list``: one weight
per particle from ``weight_list``.
"""
from __future__ import annotations

import numpy as np

from ..spec import Field, ParameterError, Spec, parse_list
from .parts import WEIGHTS, WeightsPart

__all__ = ["influence_weights"]

LEADER_WEIGHT = Field("leader_weight", 1.0, Spec(
    "w_L", "influence weight of the leaders for weights = leaders (the others weigh 1)",
    low=0.0, high=1e6))
WEIGHT_LIST = Field("weight_list", "", Spec(
    "w_j", "one influence weight per particle for weights = list", items="float",
    item_low=0.0, item_high=1e6))


def influence_weights(params, leaders: np.ndarray) -> np.ndarray | None:
    """(N,) weights of the run, or None for w ≡ 1."""
    return WEIGHTS[params.weights].weights(params, leaders)


def _none(params, leaders):
    return None


def _leaders(params, leaders):
    w = np.ones(params.n_particles)
    w[np.asarray(leaders, dtype=np.int64)] = params.leader_weight
    return w


def _list(params, leaders):
    return np.array(parse_list("weight_list", params.weight_list, "float"), dtype=np.float64)


def _check(p) -> None:
    if p.weights == "leaders" and p.leader_rule == "none":
        raise ParameterError("parameter 'weights' = 'leaders' needs leaders: leader_rule is "
                             "'none' (valid: a leader_rule other than 'none', or weights = "
                             "'list')")
    n_items = len(parse_list("weight_list", p.weight_list, "float"))
    if p.weights == "list" and n_items != p.n_particles:
        raise ParameterError(f"parameter 'weight_list' has {n_items} weights for weights = "
                             f"'list': it needs exactly n_particles = {p.n_particles}")
    if p.weights != "list" and n_items:
        raise ParameterError(f"parameter 'weight_list' is set but weights = {p.weights!r}: "
                             "set weights = 'list' or leave weight_list empty")


WEIGHTS.register(WeightsPart("none", "w = 1, the paper's model", _none, check=_check))
WEIGHTS.register(WeightsPart("leaders", "leaders weigh leader_weight, the others 1", _leaders,
                             fields=(LEADER_WEIGHT,), check=_check))
WEIGHTS.register(WeightsPart("list", "w_j from weight_list", _list, fields=(WEIGHT_LIST,),
                             check=_check))
