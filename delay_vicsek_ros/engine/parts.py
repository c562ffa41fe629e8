"""The registries of the model's parts: neighbour selection, delays, influence weights, orientation
dynamics and leader rules (docs/model-variants.md, "Contract").

A step of every variant factorises into

1. the **neighbour sums** of one time s, ``S_i(s) = Σ_{j≠i} n_ij(s) w_j h_j(s)``
   (:class:`NeighbourPart`, ``engine/neighbours/``),
2. the **delay part**, which past sums particle i uses at step t (:class:`DelayDistribution`,
   :class:`MemoryKernel`, ``engine/delays/``),
3. the **dynamics part**, which turns ``h_i(t)`` and the delayed sums into ``h_i(t+1)``,
   ``r_i(t+1)`` (:class:`DynamicsPart`, ``engine/dynamics/``),
4. the **leader rules**, which set the control arrays the dynamics consume (:class:`Rule`,
   ``engine/rules/``),

with the influence weights w_j (:class:`WeightsPart`, ``engine/weights.py``) scaling the summed
vectors. Each part is one module that builds its entry and calls ``register`` on the registry
below; its schema fields (:class:`~delay_vicsek_ros.spec.Field`) travel with the entry and
``params.py`` collects them (:func:`schema_fields`), so YAML, ``--set``, ``delay-vicsek params``,
the ROS nodes (they declare parameters by looping over the schema) and the bag provenance pick
a new part up with no edit elsewhere.

This module imports no part itself (so ``params.py`` may import it); :func:`load_parts` imports
the part packages, whose modules register themselves.
"""
from __future__ import annotations

import importlib
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Generic, Iterator, TypeVar

from ..errors import UserError
from ..spec import Field, Spec

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

__all__ = ["Registry", "NeighbourPart", "DelayDistribution", "MemoryKernel", "WeightsPart",
           "DynamicsPart", "Rule", "NEIGHBOURS", "DELAY_DISTRIBUTIONS", "MEMORY_KERNELS",
           "WEIGHTS", "DYNAMICS", "RULES", "RULE_ARGUMENTS", "PLUGINS_ENV", "PluginError",
           "load_parts", "schema_fields", "check_params"]

T = TypeVar("T")

#: the packages whose modules register parts (imported by :func:`load_parts`, in this order)
PART_PACKAGES = ("neighbours", "delays", "weights", "dynamics", "rules")


class Registry(Generic[T]):
    """Named entries of one kind of part, in registration order.

    ``key`` is the schema field that selects an entry (``neighbours``, ``dynamics`` ...; None for
    the leader rules, selected by ``leader_rule`` and by commands), ``default`` its default.
    """

    def __init__(self, kind: str, key: str | None, default: str | None, description: str):
        self.kind, self.key, self.default, self.description = kind, key, default, description
        self._entries: dict[str, T] = {}

    def register(self, entry: T) -> T:
        name = entry.name  # type: ignore[attr-defined]
        if name in self._entries:
            raise ValueError(f"{self.kind} {name!r} is registered twice")
        self._entries[name] = entry
        return entry

    def __getitem__(self, name: str) -> T:
        load_parts()
        try:
            return self._entries[name]
        except KeyError:
            raise KeyError(f"no {self.kind} {name!r}; registered: {', '.join(self.names())}") \
                from None

    def __contains__(self, name: object) -> bool:
        load_parts()
        return name in self._entries

    def __iter__(self) -> Iterator[T]:
        load_parts()
        return iter(list(self._entries.values()))

    def names(self) -> tuple[str, ...]:
        load_parts()
        return tuple(self._entries)

    def selector(self) -> Field | None:
        """The schema field choosing an entry: choices = the registered names."""
        if self.key is None:
            return None
        text = "; ".join(f"{e.name}: {e.description}" for e in self)  # type: ignore[attr-defined]
        return Field(self.key, self.default, Spec("", f"{self.description} ({text})",
                                                  choices=self.names()))


# ----------------------------------------------------------------------------- the part kinds
@dataclass(frozen=True)
class NeighbourPart:
    """Neighbour selection n_ij.

    ``build(params, workspace) -> sums`` returns the compiled neighbour sum of this run,
    ``sums(positions (N,2), vectors (N,2), out (N,2)) -> None`` with
    ``out[i] = Σ_{j≠i} n_ij vectors[j]`` (n_ij from ``positions``; all arrays float64,
    C-contiguous; ``out`` does not alias the inputs), allocation-free per call
    (``workspace``: :class:`~delay_vicsek_ros.engine.workspace.Workspace`, the shared scratch
    arrays and grid settings; a part may allocate its own scratch in ``build``).
    ``adjacency(positions, params) -> (N,N) bool`` is the independent numpy O(N²) oracle
    (``engine/brute.py``), n_ii = False. ``memory(params) -> int``: bytes of the scratch
    ``build`` allocates beyond the shared workspace (the run's memory estimate,
    ``engine/memory.py``).
    """

    name: str
    description: str
    build: Callable[[Any, Any], Callable[[Any, Any, Any], None]]
    adjacency: Callable[[Any, Any], "np.ndarray"]
    fields: tuple[Field, ...] = ()
    check: Callable[[Any], None] | None = None
    memory: Callable[[Any], int] = lambda params: 0  # noqa: E731


@dataclass(frozen=True)
class DelayDistribution:
    """Per-particle delays τ_i (steps). ``draw(params, n, rng) -> (N,) int64`` (``rng``: the
    seed's fourth stream, the *variant* stream; no draw for deterministic distributions);
    ``max_delay(params) -> int`` bounds the draws (the sum ring holds max + 1 steps)."""

    name: str
    description: str
    draw: Callable[[Any, int, Any], "np.ndarray"]
    max_delay: Callable[[Any], int]
    fields: tuple[Field, ...] = ()
    check: Callable[[Any], None] | None = None


@dataclass(frozen=True)
class MemoryKernel:
    """Memory kernel w_k, k = 0..K, Σ w_k = 1: ``weights(params) -> (K+1,) float64``;
    ``None`` for the entry ``none`` (no kernel: the delay distribution decides).

    ``recursion(params) -> (a, α) or None``: when it gives a pair, the kernel is the untruncated
    cascade of α geometric filters, w_k = C(k+α−1, k) (1 − a)^α a^k (α = 1: the geometric
    kernel), and is computed by the exact recursions E_s(t) = a E_s(t−1) + (1 − a) E_{s−1}(t),
    E_0 = S (O(α N) per step, no ring); ``weights`` then gives its truncation (the oracle's and
    the provenance's)."""

    name: str
    description: str
    weights: Callable[[Any], "np.ndarray | None"]
    recursion: Callable[[Any], "tuple[float, int] | None"] | None = None
    fields: tuple[Field, ...] = ()
    check: Callable[[Any], None] | None = None


@dataclass(frozen=True)
class WeightsPart:
    """Influence weights w_j: ``weights(params, leaders (N_L,)) -> (N,) float64 or None``
    (None: w ≡ 1, the headings are summed as they are -- bit for bit the plain model)."""

    name: str
    description: str
    weights: Callable[[Any, "np.ndarray"], "np.ndarray | None"]
    fields: tuple[Field, ...] = ()
    check: Callable[[Any], None] | None = None


@dataclass(frozen=True)
class DynamicsPart:
    """Orientation dynamics: ``build(params, n) -> Dynamics`` (compiled) and
    ``oracle(params, n) -> Dynamics`` (plain numpy, for the brute-force backend), where a
    Dynamics object has

    * ``draw(rng, n) -> noise`` — this step's draws from the noise stream (Vicsek: ``rng.random(n)``),
    * ``start(positions, headings)`` — set its own state at t = 0 (e.g. the spins),
    * ``step(cur_pos, cur_head, sums, noise, eta, driven, rotation, out_pos, out_head)`` —
      h(t+1), r(t+1) from h(t), r(t) and ``sums`` (N,2) = the delayed neighbour term S̃_i;
      ``driven`` (N,) bool, ``rotation`` (N,) rad: the leader control arrays,
    * ``copy()`` — an independent copy (``Simulation.fork``), ``extra()`` — a dict of its state
      arrays (empty for Vicsek).

    ``step_length(params) -> float``: the distance a particle moves in one step (Vicsek: v0;
    a part with a model time step dt: v0·dt); the straight-motion history t < 0 is spaced by it
    (``engine/initial.straight_lag``). ``memory(params) -> int``: bytes of its own state arrays
    (the run's memory estimate, ``engine/memory.py``).
    """

    name: str
    description: str
    build: Callable[[Any, int], Any]
    oracle: Callable[[Any, int], Any]
    fields: tuple[Field, ...] = ()
    check: Callable[[Any], None] | None = None
    step_length: Callable[[Any], float] = lambda params: float(params.speed)  # noqa: E731
    memory: Callable[[Any], int] = lambda params: 0  # noqa: E731


@dataclass(frozen=True)
class Rule:
    """A leader rule. ``apply(controls, indices, angle, headings)`` sets the control arrays
    (``controls.driven``, ``controls.rotation``) of the leaders and may rotate their current
    headings h(t) (N,2) in place; ``leaders``: ``"one"`` (particle 0, placed by
    ``leader_position``) or ``"many"`` (``n_leaders`` drawn from the leader stream) when it is a
    scenario's ``leader_rule``; ``scenario``: selectable as ``leader_rule`` (release is not);
    ``follow_up(command, params) -> LeaderCommand | None``: a command the rule schedules itself
    when one of its commands takes effect (a periodic rule); a later command for the same leaders
    cancels it.

    How the nodes drive it live (``nodes/interface.py`` builds the ``leader/*`` rows of the
    topic table from these and checks the names, the leader_controller subscribes to each):
    ``topic`` — the input topic's name relative to ``leader/`` (default: the rule's name);
    ``argument`` — ``"angle"`` (the message carries φ in rad: std_msgs/Float64) or ``"none"``
    (the command has no angle: std_msgs/Empty, φ = 0); ``topic_doc`` — one line for the topic table (default: the
    description). ``impulse``: the command rotates h(t) once at its step and leaves the leaders
    free (kick, pulse), so Φ relaxes after it: the live analysis measures a relaxation time
    after every such command (``analysis/stream.py``)."""

    name: str
    description: str
    apply: Callable[[Any, Any, float, Any], None]
    leaders: str = "one"
    scenario: bool = True
    follow_up: Callable[[Any, Any], Any] | None = None
    fields: tuple[Field, ...] = ()
    check: Callable[[Any], None] | None = None
    topic: str | None = None
    argument: str = "angle"
    topic_doc: str = ""
    impulse: bool = False

    def __post_init__(self) -> None:
        if self.topic is None:
            object.__setattr__(self, "topic", self.name)
        if not self.topic_doc:
            object.__setattr__(self, "topic_doc", self.description)
        if self.argument not in RULE_ARGUMENTS:
            raise ValueError(f"leader rule {self.name!r}: argument {self.argument!r} must be "
                             f"one of {', '.join(RULE_ARGUMENTS)}")
        if self.leaders not in ("one", "many"):
            raise ValueError(f"leader rule {self.name!r}: leaders {self.leaders!r} must be "
                             "'one' or 'many'")


#: what a rule's live command carries: ``angle`` (φ, rad) or ``none``
RULE_ARGUMENTS = ("angle", "none")


NEIGHBOURS: Registry[NeighbourPart] = Registry(
    "neighbour part", "neighbours", "metric", "neighbour selection n_ij")
DELAY_DISTRIBUTIONS: Registry[DelayDistribution] = Registry(
    "delay distribution", "delay_distribution", "constant", "per-particle delays τ_i")
MEMORY_KERNELS: Registry[MemoryKernel] = Registry(
    "memory kernel", "memory_kernel", "none",
    "neighbour term Σ_k w_k S_i(t-k) over past steps")
WEIGHTS: Registry[WeightsPart] = Registry("weights part", "weights", "none",
                                          "influence weights w_j")
DYNAMICS: Registry[DynamicsPart] = Registry("dynamics part", "dynamics", "vicsek",
                                            "orientation dynamics")
RULES: Registry[Rule] = Registry("leader rule", None, None, "leader rules")

_REGISTRIES = (NEIGHBOURS, DELAY_DISTRIBUTIONS, MEMORY_KERNELS, WEIGHTS, DYNAMICS, RULES)
_LOADED: list[bool] = []


#: environment variable naming extra modules that register parts (comma-separated module
#: names, imported after the built-in packages): a part defined outside this package
PLUGINS_ENV = "DELAY_VICSEK_PARTS"


class PluginError(UserError):
    """A module named in ``DELAY_VICSEK_PARTS`` cannot be imported (the message says which).

    Raised by the first use of a registry (the schema's import collects the parts' fields); the
    CLI and the node programs (:mod:`delay_vicsek_ros.nodes`) report it in one line."""


def load_parts() -> None:
    """Import the part packages (their modules register themselves), then the modules named in
    ``$DELAY_VICSEK_PARTS``; idempotent once it succeeded. A plugin that cannot be imported
    raises :class:`PluginError` on every call, so that a caller who catches it never goes on
    with registries (and a schema) that silently lack the plugin's parts."""
    if _LOADED:
        return
    _LOADED.append(True)
    for pkg in PART_PACKAGES:
        importlib.import_module(f"{__package__}.{pkg}")
    for name in (s.strip() for s in os.environ.get(PLUGINS_ENV, "").split(",")):
        if not name:
            continue
        try:
            importlib.import_module(name)
        except ImportError as exc:
            _LOADED.clear()      # not loaded: the next use tries again, and fails the same way
            raise PluginError(f"{PLUGINS_ENV}={os.environ[PLUGINS_ENV]!r}: cannot import "
                              f"module {name!r} ({exc}); valid: importable module names, "
                              "comma-separated") from None


def schema_fields() -> list[Field]:
    """The parts' schema fields in order: per registry its selector, then its entries' fields
    (a field several entries share is declared identically by each, listed once)."""
    out: dict[str, Field] = {}
    for reg in _REGISTRIES:
        sel = reg.selector()
        if sel is not None:
            out[sel.name] = sel
        for entry in reg:
            for f in entry.fields:  # type: ignore[attr-defined]
                if f.name in out and out[f.name] != f:
                    raise ValueError(f"schema field {f.name!r} declared differently by two "
                                     f"{reg.kind}s")
                out[f.name] = f
    return list(out.values())


def check_params(params: Any) -> None:
    """Run every registered part's cross-field check (each raises ParameterError)."""
    seen = set()
    for reg in _REGISTRIES:
        for entry in reg:
            chk = entry.check  # type: ignore[attr-defined]
            if chk is not None and chk not in seen:
                seen.add(chk)
                chk(params)
