"""Parameters from files and the command line: YAML configs, packaged scenarios, ``--set``.

The schema itself (:class:`SimParams`, :data:`SCHEMA`, :func:`make_params`) lives in the engine's
layer, :mod:`delay_vicsek_ros.engine.schema`, and is re-exported here; this module adds what reads
text: strict YAML (YAML-1.1 traps such as ``yes``/``1e3`` refused), ROS params files, the
packaged scenarios of ``config/`` and ``key=value`` overrides. Errors are :class:`ParameterError`
naming the key, the value and the valid range.
"""
from __future__ import annotations

import functools
import os
import re
from typing import Any, Mapping

from .engine.schema import (BOUNDARIES, DEFAULTS, FIELD_TYPES, HEADING_INITS, INITS,
                            LEADER_POSITIONS, LEADER_RULES, SCHEMA, SimParams, make_params)
from .spec import Field, ParameterError, Spec

__all__ = [
    "ParameterError", "Spec", "Field", "SimParams", "SCHEMA", "DEFAULTS", "make_params",
    "load_yaml", "load_config", "parse_override", "config_path", "list_configs",
    "BOUNDARIES", "INITS", "HEADING_INITS", "LEADER_POSITIONS", "LEADER_RULES",
]


# ---------------------------------------------------------------------- YAML and overrides
def _unwrap_ros(data: Mapping[str, Any], path: str) -> dict[str, Any]:
    """Accept a plain mapping or a ROS params file (``node: {ros__parameters: {...}}``)."""
    if any(isinstance(v, Mapping) and "ros__parameters" in v for v in data.values()):
        merged: dict[str, Any] = {}
        for node, body in data.items():
            if not (isinstance(body, Mapping) and isinstance(body.get("ros__parameters"),
                                                             Mapping)):
                raise ParameterError(f"{path}: entry {node!r} has no 'ros__parameters' mapping")
            merged.update(body["ros__parameters"])
        return merged
    return dict(data)


#: largest config file read (scenario files are a few hundred bytes)
MAX_CONFIG_BYTES = 1 << 20

_DECIMAL_INT = re.compile(r"^[-+]?(0|[1-9][0-9]*)$")
_YAML11_BOOLS = ("yes", "no", "on", "off", "y", "n")


def _yaml11_trap(node) -> str | None:
    """Why a plain YAML scalar means something other than it seems (PyYAML reads YAML 1.1:
    ``010`` is octal 8, ``0x10`` is 16, ``1:30`` is 90, ``1_000`` is 1000, ``on`` is true), with
    what to write instead; None if the scalar is unambiguous."""
    import yaml

    if not isinstance(node, yaml.ScalarNode) or node.style is not None:
        return None   # quoted scalars are strings, as written
    text, tag = node.value, node.tag
    if tag == "tag:yaml.org,2002:int" and not _DECIMAL_INT.match(text):
        value = yaml.safe_load(text)
        write = str(value)
        if ":" in text:
            kind = "a base-60 (sexagesimal) number"
        elif "_" in text:
            kind = "a number with digit separators"
        elif text.lstrip("+-").lower().startswith(("0x", "0b", "0o")):
            kind = "a hexadecimal, binary or octal number"
        else:
            kind = "an octal number (leading zero)"
            decimal = int(text, 10)
            write = f"{decimal} (or {value})" if decimal != value else str(value)
        return (f"{text!r} is read by YAML 1.1 as {kind}, = {value}; write plain decimal "
                f"digits, e.g. {write}; quote it for a string")
    if tag == "tag:yaml.org,2002:float" and (":" in text or "_" in text):
        value = yaml.safe_load(text)
        return (f"{text!r} is read by YAML 1.1 as {value!r} (base 60 or digit separators); "
                f"write {value!r} or quote it for a string")
    if tag == "tag:yaml.org,2002:bool" and text.lower() in _YAML11_BOOLS:
        return (f"{text!r} is read by YAML 1.1 as {text.lower() in ('yes', 'on', 'y')}; "
                f"quote it ('{text}') for a string, or write true or false")
    return None


#: deepest nesting of YAML collections a config or a --set value may have (a ROS params file
#: with a list value needs 4)
MAX_NESTING = 16
#: longest integer literal read (the widest valid value, a 64-bit seed, has 20 digits)
MAX_INT_DIGITS = 100
_INT_LITERAL = re.compile(r"^[-+]?[0-9][0-9_]*$")


def _check_yaml_size(text: str, where: str, key: str | None = None) -> None:
    """Refuse, naming the parameter, YAML that would break the loader instead of failing a
    check: collections nested deeper than :data:`MAX_NESTING` (the loader recurses) and
    integers longer than :data:`MAX_INT_DIGITS` digits (Python refuses to convert more than
    4300). The text is only tokenized (no recursion); YAML errors are left to the loader."""
    import yaml

    opening = (yaml.FlowSequenceStartToken, yaml.FlowMappingStartToken,
               yaml.BlockSequenceStartToken, yaml.BlockMappingStartToken)
    closing = (yaml.FlowSequenceEndToken, yaml.FlowMappingEndToken, yaml.BlockEndToken)
    depth, after_key = 0, False
    try:
        for tok in yaml.scan(text, Loader=yaml.SafeLoader):
            if isinstance(tok, opening):
                depth += 1
                if depth > MAX_NESTING:
                    name = f"'{key}'" if key else "a value"
                    raise ParameterError(
                        f"{where}, line {tok.start_mark.line + 1}: {name} is nested more than "
                        f"{MAX_NESTING} levels deep; a parameter is a number, a string or a "
                        "flat list")
            elif isinstance(tok, closing):
                depth -= 1
            elif isinstance(tok, yaml.KeyToken):
                after_key = True
            elif isinstance(tok, yaml.ScalarToken):
                if after_key:
                    key, after_key = tok.value, False
                elif tok.plain and _INT_LITERAL.match(tok.value):
                    digits = sum(c.isdigit() for c in tok.value)
                    if digits > MAX_INT_DIGITS:
                        spec = SCHEMA.get(key) if key else None
                        rng = (f": valid range {spec.range_text()}" if spec is not None
                               else f"; at most {MAX_INT_DIGITS} digits")
                        raise ParameterError(
                            f"{where}, line {tok.start_mark.line + 1}: "
                            f"{repr(key) if key else 'a value'} = {tok.value[:12]}... "
                            f"({digits} digits) is out of range{rng}")
    except yaml.YAMLError:
        return


#: numbers in scientific notation that YAML 1.1 leaves as strings (``1e-3``, ``5E5``,
#: ``1.0e3``: PyYAML wants a dot and a signed exponent); read as floats, as YAML 1.2 does
_SCIENTIFIC = re.compile(r"^[-+]?([0-9]+(\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$")


@functools.lru_cache(maxsize=None)
def _strict_loader():
    """A SafeLoader that refuses duplicate keys and the YAML 1.1 number and boolean forms that
    mean something other than they seem (see :func:`_yaml11_trap`), and reads ``1e-3`` as a
    number."""
    import yaml

    class StrictLoader(yaml.SafeLoader):
        def construct_mapping(self, node, deep=False):
            if isinstance(node, yaml.MappingNode):
                seen: dict = {}
                for key_node, value_node in node.value:
                    key = self.construct_object(key_node, deep=True)
                    line = key_node.start_mark.line + 1
                    try:
                        hash(key)
                    except TypeError:
                        continue   # the base class reports unhashable keys
                    if key in seen:
                        raise _YamlRuleError(f"line {line}: key {key!r} appears twice (lines "
                                             f"{seen[key]} and {line}); give each key once")
                    seen[key] = line
                    trap = _yaml11_trap(value_node)
                    if trap is not None:
                        raise _YamlRuleError(f"line {value_node.start_mark.line + 1}: '{key}': "
                                             f"{trap}")
            return super().construct_mapping(node, deep)

    StrictLoader.add_implicit_resolver("tag:yaml.org,2002:float", _SCIENTIFIC,
                                       list("-+0123456789."))
    return StrictLoader


class _YamlRuleError(ValueError):
    """A config text breaks one of the loader's rules (duplicate key, ambiguous YAML 1.1)."""


def _read_config_text(path: str) -> str:
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_CONFIG_BYTES + 1)
    except OSError as exc:
        raise ParameterError(f"cannot read config file {path!r}: {exc.strerror}") from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ParameterError(f"config file {path!r} is larger than {MAX_CONFIG_BYTES} bytes "
                             f"(the limit for a config; scenario files are a few hundred bytes)")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParameterError(f"config file {path!r} is not UTF-8 text: byte "
                             f"0x{raw[exc.start]:02x} at offset {exc.start}") from None


def load_yaml(path: str | os.PathLike) -> dict[str, Any]:
    """Read a YAML config (plain mapping or ROS params-file layout) into a dict of raw values.

    At most :data:`MAX_CONFIG_BYTES` are read; the text must be UTF-8; duplicate keys and the
    YAML 1.1 forms ``010`` (octal), ``0x10``, ``1:30`` (base 60), ``1_000``, ``on``/``off``/
    ``yes``/``no`` are errors that say what to write instead.
    """
    import yaml

    path = os.fspath(path)
    text = _read_config_text(path)
    _check_yaml_size(text, f"config file {path!r}")
    try:
        data = yaml.load(text, Loader=_strict_loader())
    except _YamlRuleError as exc:
        raise ParameterError(f"config file {path!r}, {exc}") from None
    except yaml.YAMLError as exc:
        raise ParameterError(f"config file {path!r} is not valid YAML: "
                             f"{' '.join(str(exc).split())}") from None
    if data is None:
        raise ParameterError(f"config file {path!r} is empty")
    if not isinstance(data, Mapping):
        raise ParameterError(f"config file {path!r} must hold a mapping of parameters, "
                             f"got {type(data).__name__}")
    return _unwrap_ros(data, path)


def parse_override(text: str) -> tuple[str, Any]:
    """Parse one ``key=value`` override; the value is read as YAML (``5``, ``0.1``, ``periodic``)
    with the loader's rules: ``delay=010``, ``0x10``, ``1:30``, ``1_000`` are errors."""
    import yaml

    if "=" not in text:
        raise ParameterError(f"override {text!r} must have the form key=value")
    key, raw = text.split("=", 1)
    key = key.strip()
    if key not in SCHEMA:
        raise ParameterError(f"unknown parameter {key!r} in override {text!r}; "
                             f"valid keys: {', '.join(SCHEMA)}")
    _check_yaml_size(raw, f"override --set {key}=...", key)
    try:
        node = yaml.compose(raw, Loader=_strict_loader())
        trap = _yaml11_trap(node) if FIELD_TYPES[key] is not str else None
        if trap is not None:
            raise ParameterError(f"override {text!r}: {trap}")
        value = yaml.load(raw, Loader=_strict_loader())
    except (yaml.YAMLError, _YamlRuleError):
        value = raw
    if FIELD_TYPES[key] is str and not isinstance(value, str):
        value = raw.strip()
    if isinstance(value, str) and FIELD_TYPES[key] is not str:
        low = value.strip().lower()
        if low in ("nan", ".nan", "inf", "+inf", "-inf", ".inf", "-.inf"):
            value = float(low.replace(".", ""))
    return key, value


def config_dir() -> str:
    """The package's config folder (works with ``pip install -e`` and from a colcon install)."""
    return os.path.join(os.path.dirname(os.path.abspath(__file__)), "config")


def list_configs() -> list[str]:
    return sorted(f[:-5] for f in os.listdir(config_dir()) if f.endswith(".yaml"))


def config_path(name_or_path: str | os.PathLike) -> str:
    """Resolve a config: an existing file path, or the name of a packaged scenario."""
    p = os.fspath(name_or_path)
    if os.path.exists(p):
        return p
    cand = os.path.join(config_dir(), p if p.endswith(".yaml") else p + ".yaml")
    if os.path.exists(cand):
        return cand
    raise ParameterError(f"config {p!r} is neither a file nor a packaged scenario; packaged "
                         f"scenarios: {', '.join(list_configs())}")


def load_config(name_or_path: str | os.PathLike,
                overrides: Mapping[str, Any] | None = None) -> SimParams:
    """YAML file (or packaged scenario name) + overrides -> validated :class:`SimParams`."""
    values = load_yaml(config_path(name_or_path))
    values.update(overrides or {})
    return make_params(values)
