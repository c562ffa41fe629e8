"""Node parameters from the one schema (``params.SCHEMA``): descriptors with symbol, unit and
range, the validated :class:`SimParams` of a node, live changes through the schema, and the
node-only parameters (with ranges). rclpy message classes are imported lazily.

Only the simulator has live model parameters (``noise``); in the other nodes every model
parameter is read-only (``ros2 param set /analyzer noise 0.3`` is refused: it would do nothing).
"""
from __future__ import annotations

import math
from typing import Any

from ..engine import leader_indices
from ..params import DEFAULTS, SCHEMA, ParameterError, SimParams, make_params
from .interface import NodeError

__all__ = ["declare_sim_params", "declare_node_param", "coerce_live_parameters",
           "validate_live_change", "scenario_leaders"]


# --------------------------------------------------------------------------------- leaders
def scenario_leaders(params: SimParams) -> tuple[int, ...]:
    """Leader indices of a scenario, drawn exactly as the batch run draws them (the seed's
    initial-condition and leader streams): the simulator, the leader controller and the batch
    path agree on who leads."""
    return tuple(int(i) for i in leader_indices(params))


# ------------------------------------------------------------------------------- parameters
def _descriptor(key: str, read_only: bool | None = None):
    from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                    ParameterType)

    spec = SCHEMA[key]
    default = DEFAULTS[key]
    sym = f"{spec.symbol}: " if spec.symbol else ""
    unit = f" [{spec.unit}]" if spec.unit else ""
    desc = ParameterDescriptor(
        name=key,
        description=f"{sym}{spec.description}{unit}; valid {spec.range_text()}",
        additional_constraints=spec.range_text(),
        read_only=(not spec.live) if read_only is None else read_only,
    )
    if isinstance(default, bool):  # (no bool in the schema today)
        desc.type = ParameterType.PARAMETER_BOOL
    elif isinstance(default, int):
        desc.type = ParameterType.PARAMETER_INTEGER
        desc.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                           step=1)]
    elif isinstance(default, float):
        desc.type = ParameterType.PARAMETER_DOUBLE
        desc.floating_point_range = [FloatingPointRange(from_value=float(spec.low),
                                                        to_value=float(spec.high), step=0.0)]
    else:
        desc.type = ParameterType.PARAMETER_STRING
    return desc


def _coerce(key: str, value: Any) -> Any:
    """ROS params files write 1 for 1.0: an integral value is accepted for a float parameter
    (and an integral float for an integer one), as make_params accepts it."""
    default = DEFAULTS[key]
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if (isinstance(default, int) and isinstance(value, float) and math.isfinite(value)
            and value == int(value)):
        return int(value)
    return value


def declare_sim_params(node, *, live: bool = False) -> SimParams:
    """Declare every field of :class:`SimParams` on ``node`` (descriptors with symbol, unit and
    range) and return the validated SimParams. ``live``: the schema's ``live`` fields may change
    while the node runs (the simulator); otherwise every field is read-only (a node on which a
    change would have no effect).

    The values (defaults, overridden by ``--params-file`` / ``-p``) are validated through the
    schema *before* declaring, so a bad value ends with the schema's one-line ParameterError
    naming the key, the value and the valid range, not with an rclpy exception.
    """
    overrides = getattr(node, "_parameter_overrides", {})   # rclpy: name -> Parameter
    values = {}
    for key in SCHEMA:
        if key in overrides:
            values[key] = _coerce(key, overrides[key].value)
        else:
            values[key] = DEFAULTS[key]
    params = make_params(values)   # ParameterError on any bad value
    for key in SCHEMA:
        node.declare_parameter(key, getattr(params, key),
                               _descriptor(key, None if live else True),
                               ignore_override=True)
    return params


def coerce_live_parameters(parameters):
    """A pre-set callback: ``ros2 param set /simulator noise 0`` sends an INTEGER; make it the
    DOUBLE the descriptor expects (the schema's own coercion)."""
    from rclpy.parameter import Parameter

    out = []
    for p in parameters:
        if p.name in SCHEMA and p.type_ == Parameter.Type.INTEGER and \
                isinstance(DEFAULTS[p.name], float):
            p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
        out.append(p)
    return out


def validate_live_change(params: SimParams, parameters) -> tuple[SimParams | None, str]:
    """Validate a parameter change through the schema: (new SimParams, "") or (None, reason)."""
    changes = {p.name: p.value for p in parameters if p.name in SCHEMA}
    for name in changes:
        if not SCHEMA[name].live:
            return None, (f"parameter '{name}' is read-only while the simulation runs (only "
                          f"{', '.join(k for k, s in SCHEMA.items() if s.live)} may change)")
    if not changes:
        return params, ""
    try:
        return params.replace(**changes), ""
    except ParameterError as exc:
        return None, str(exc)


def declare_node_param(node, name: str, default: Any, description: str, *,
                       low: float | None = None, high: float | None = None,
                       read_only: bool = True):
    """Declare one node-only parameter (with a range for numbers) and return its value."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    desc = ParameterDescriptor(name=name, description=description, read_only=read_only)
    rng = ""
    if isinstance(default, bool):
        pass
    elif isinstance(default, int) and low is not None:
        desc.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
        rng = f"[{int(low)}, {int(high)}]"
    elif isinstance(default, float) and low is not None:
        desc.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                        to_value=float(high), step=0.0)]
        rng = f"[{low:g}, {high:g}]"
    if rng:
        desc.additional_constraints = rng
    overrides = getattr(node, "_parameter_overrides", {})
    value = default
    if name in overrides:
        value = overrides[name].value
        if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if type(value) is not type(default):
            raise NodeError(f"parameter '{name}' must be of type {type(default).__name__}, got "
                            f"{value!r}")
        if low is not None and not (low <= value <= high):
            raise NodeError(f"parameter '{name}' = {value!r} is out of range: valid range {rng}")
    node.declare_parameter(name, value, desc, ignore_override=True)
    return value
