"""The one parameter schema of the project (the engine's layer: config files are read by
:mod:`delay_vicsek_ros.params`).

Every parameter of a run is a field of the frozen dataclass :class:`SimParams`. Its metadata
(paper symbol, meaning, unit, valid range, whether it may change while a simulation runs) lives in
:data:`SCHEMA`, and the YAML loader, the CLI (``--set key=value``) and the ROS nodes (which declare
their parameters by looping over :data:`SCHEMA`) all build a :class:`SimParams` through
:func:`make_params`, so there is exactly one place where a value is checked.

Errors are :class:`ParameterError` (a ``ValueError``) naming the key, the value and the valid range.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

from ..spec import Field, ParameterError, Spec, format_list, parse_list
from . import parts as _parts

__all__ = ["ParameterError", "Spec", "Field", "SimParams", "SCHEMA", "DEFAULTS", "make_params"]

BOUNDARIES = ("open", "periodic")
INITS = ("disc", "uniform")
HEADING_INITS = ("aligned", "random")
LEADER_POSITIONS = ("front", "center", "random")
#: ``leader_rule`` choices: none and the registered rules a scenario may select
LEADER_RULES = ("none",) + tuple(r.name for r in _parts.RULES if r.scenario)


def _p(default, symbol, description, unit="", **kw):
    return field(default=default, metadata={"spec": Spec(symbol, description, unit, **kw)})


def _with_part_fields(cls):
    """Append the model parts' schema fields (``engine.parts.schema_fields``) to the class
    before it becomes a dataclass: each part declares its fields in its own module."""
    for f in _parts.schema_fields():
        if f.name in cls.__annotations__:
            raise TypeError(f"schema field {f.name!r} is declared twice")
        cls.__annotations__[f.name] = type(f.default).__name__
        setattr(cls, f.name, field(default=f.default, metadata={"spec": f.spec}))
    return cls


def _rule_text() -> str:
    return "; ".join(f"{r.name}: {r.description}" for r in _parts.RULES if r.scenario)


@dataclass(frozen=True)
@_with_part_fields
class SimParams:
    """All parameters of one delay-Vicsek run (Geiss, Kroy & Holubec, Eqs. 1-3 and 15).

    Lengths are in units of the interaction radius R, times in units of the step Δt = 1.
    """

    # --- model, Eq. (1)-(2)
    n_particles: int = _p(30, "N", "number of particles", low=1, high=10_000_000)
    speed: float = _p(0.5, "v0", "constant speed (v0 = 0: static network, Sec. V.A)", "R/step",
                      low=0.0, high=1e3)
    noise: float = _p(0.0, "η", "noise amplitude: rotation uniform on [-η, η]", "rad",
                      low=0.0, high=math.pi, live=True)
    delay: int = _p(0, "τ", "delay of the neighbours' positions and velocities", "steps",
                    low=0, high=100_000)
    radius: float = _p(1.0, "R", "interaction radius (the length unit; the paper sets R = 1)", "R",
                       low=0.0, high=1e6, low_open=True)
    # --- space
    boundary: str = _p("open", "", "open space or a periodic L x L box (minimum image)",
                       choices=BOUNDARIES)
    box_size: float = _p(0.0, "L", "periodic box side; 0 = from density, L = sqrt(N/ρ0)", "R",
                         low=0.0, high=1e7)
    density: float = _p(4.0, "ρ0", "number density N/L² used when box_size = 0", "1/R²",
                        low=0.0, high=1e6, low_open=True)
    # --- initial condition
    init: str = _p("disc", "", "initial positions: uniform in a disc of diameter L_F at the origin "
                   "(Sec. III) or uniform in the periodic box (Sec. VI)", choices=INITS)
    flock_diameter: float = _p(3.0, "L_F", "diameter of the initial disc", "R", low=0.0,
                               high=1e6, low_open=True)
    initial_headings: str = _p("aligned", "θ_i(0)", "all along +x, or uniform random",
                               choices=HEADING_INITS)
    # --- leader
    leader_position: str = _p("front", "r_L(0)", "front: (leader_front_factor·L_F/2, 0); "
                              "center: the origin; random: a random particle",
                              choices=LEADER_POSITIONS)
    leader_front_factor: float = _p(1.0, "", "leader x-offset in flock radii L_F/2 for "
                                    "leader_position = front (the paper's literal (L_F, 0) is 2)",
                                    low=0.0, high=100.0)
    leader_rule: str = _p("none", "", _rule_text(), choices=LEADER_RULES)
    turn_angle: float = _p(0.0, "φ", "turn angle (per step for turn and bias, once for kick and "
                           "hold)", "rad", low=-math.pi, high=math.pi)
    leader_start: int = _p(0, "t_I", "step at which the leader rule switches on", "steps",
                           low=0, high=10**12)
    n_leaders: int = _p(1, "N_L", "number of leaders (bias draws them at random)", low=0,
                        high=10_000_000)
    # --- run
    steps: int = _p(1000, "", "number of steps to simulate", "steps", low=0, high=10**12)
    record_every: int = _p(1, "", "record (and publish) every k-th step", "steps", low=1,
                           high=10**12)
    seed: int = _p(0, "", "seed of the numpy Generator (initial condition, leaders, noise)",
                   low=0, high=2**63 - 1)
    time_step: float = _p(1.0, "Δt", "simulation time of one step, for bag and /clock stamps", "s",
                          low=0.0, high=1e6, low_open=True)
    frame_id: str = _p("world", "", "frame_id of the published poses (no NUL)")
    threads: int = _p(1, "", "threads that step one flock (the trajectory is the same bit for "
                      "bit for every value; at most one per 2000 particles is used)",
                      low=1, high=256)

    # ------------------------------------------------------------------ derived
    @property
    def periodic(self) -> bool:
        return self.boundary == "periodic"

    @property
    def box_length(self) -> float:
        """Side L of the periodic box (from density when box_size = 0); inf for open space."""
        if not self.periodic:
            return math.inf
        if self.box_size > 0:
            return self.box_size
        return math.sqrt(self.n_particles / self.density)

    @property
    def time_step_ns(self) -> int:
        return int(round(self.time_step * 1e9))

    def stamp_ns(self, step: int) -> int:
        """Simulation time of step ``step``: ``step * time_step`` in integer nanoseconds."""
        return int(step) * self.time_step_ns

    @property
    def bias_strength(self) -> float:
        """σ = φ N_L / N (Sec. VI); 0 unless the leader rule is bias."""
        if self.leader_rule != "bias":
            return 0.0
        return self.turn_angle * self.n_leaders / self.n_particles

    def replace(self, **changes: Any) -> "SimParams":
        return make_params(self.to_dict() | changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def __post_init__(self) -> None:
        _validate(self)


SCHEMA: dict[str, Spec] = {f.name: f.metadata["spec"] for f in fields(SimParams)}
FIELD_TYPES: dict[str, type] = {f.name: type(f.default) for f in fields(SimParams)}
DEFAULTS: dict[str, Any] = {f.name: f.default for f in fields(SimParams)}


def _check_value(key: str, value: Any) -> Any:
    """Coerce ``value`` to the type of ``key`` and check its range; return the coerced value."""
    spec, typ = SCHEMA[key], FIELD_TYPES[key]
    rng = spec.range_text()
    if spec.items:
        return _check_list(key, spec, value)
    if typ is str:
        if not isinstance(value, str):
            raise ParameterError(f"parameter '{key}' must be a string ({rng}), got {value!r}")
        if spec.choices and value not in spec.choices:
            raise ParameterError(f"parameter '{key}' = {value!r} is not valid: expected {rng}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        kind = "an integer" if typ is int else "a number"
        raise ParameterError(f"parameter '{key}' must be {kind} in {rng}, got {value!r}")
    if typ is int:
        if isinstance(value, float):
            if not math.isfinite(value) or value != int(value):
                raise ParameterError(
                    f"parameter '{key}' must be an integer in {rng}, got {value!r}")
        value = int(value)
    else:
        value = float(value)
        if not math.isfinite(value):
            raise ParameterError(f"parameter '{key}' must be finite, in {rng}; got {value!r}")
    too_low = spec.low is not None and (value <= spec.low if spec.low_open else value < spec.low)
    too_high = spec.high is not None and value > spec.high
    if too_low or too_high:
        raise ParameterError(f"parameter '{key}' = {value!r} is out of range: valid range {rng}")
    return value


def _check_list(key: str, spec: Spec, value: Any) -> str:
    """A list parameter: a list/tuple of numbers or their comma-separated string -> the
    canonical string; every item in the spec's range."""
    if isinstance(value, (list, tuple)):
        bad = [v for v in value if isinstance(v, bool) or not isinstance(v, (int, float))]
        if bad:
            raise ParameterError(f"parameter '{key}' must hold numbers ({spec.range_text()}), "
                                 f"got {bad[0]!r}")
        items = parse_list(key, ",".join(repr(v) for v in value), spec.items)
    elif isinstance(value, str):
        items = parse_list(key, value, spec.items)
    else:
        raise ParameterError(f"parameter '{key}' must be {spec.range_text()}, got {value!r}")
    item_spec = spec.item_spec()
    for v in items:
        if not math.isfinite(v):
            raise ParameterError(f"parameter '{key}' item {v!r} must be finite, in "
                                 f"{item_spec.range_text()}")
        too_low = item_spec.low is not None and (v <= item_spec.low if item_spec.low_open
                                                 else v < item_spec.low)
        if too_low or (item_spec.high is not None and v > item_spec.high):
            raise ParameterError(f"parameter '{key}' item {v!r} is out of range: valid range "
                                 f"{item_spec.range_text()}")
    return format_list(items, spec.items)


def _validate(p: SimParams) -> None:
    for key in SCHEMA:
        coerced = _check_value(key, getattr(p, key))
        object.__setattr__(p, key, coerced)
    if p.n_leaders > p.n_particles:
        raise ParameterError(
            f"parameter 'n_leaders' = {p.n_leaders} exceeds n_particles = {p.n_particles}: "
            f"valid range [0, {p.n_particles}]")
    if p.leader_rule != "none" and p.n_leaders < 1:
        raise ParameterError(
            f"parameter 'n_leaders' = 0 with leader_rule = {p.leader_rule!r}: valid range "
            f"[1, {p.n_particles}]")
    if (p.leader_rule != "none" and _parts.RULES[p.leader_rule].leaders == "one"
            and p.n_leaders != 1):
        raise ParameterError(
            f"parameter 'n_leaders' = {p.n_leaders} with leader_rule = {p.leader_rule!r}: this "
            "rule drives a single leader, valid range [1, 1]")
    if p.periodic:
        L = p.box_length
        if L < 3 * p.radius:
            raise ParameterError(
                f"periodic box too small for the cell list: L = {L:g} (box_size = {p.box_size:g},"
                f" density = {p.density:g}) must be >= 3 R = {3 * p.radius:g}")
        if p.init == "disc" and p.flock_diameter > L:
            raise ParameterError(
                f"parameter 'flock_diameter' = {p.flock_diameter:g} does not fit in the periodic "
                f"box of side {L:g}: valid range (0, {L:g}]")
    _parts.check_params(p)   # the model parts' cross-field checks


def make_params(values: Mapping[str, Any] | None = None, /, **kw: Any) -> SimParams:
    """Build validated :class:`SimParams` from a mapping (unknown keys are an error)."""
    merged = dict(values or {}) | kw
    unknown = sorted(set(merged) - set(SCHEMA))
    if unknown:
        raise ParameterError(
            f"unknown parameter{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))}; "
            f"valid keys: {', '.join(SCHEMA)}")
    return SimParams(**merged)
