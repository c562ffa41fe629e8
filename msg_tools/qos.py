"""Offered-QoS profiles of a bag's topics, in the form rosbag2 Jazzy records them.

rosbag2 records the QoS a publisher offered as seen through discovery: history unknown, depth
0, infinite durations written as sec 9223372036, nsec 854775807. :data:`QOS_PRESETS` names three
common profiles; :func:`qos_profiles` validates a preset name, a (partial) dict or a list of
those, and raises :class:`~msg_tools.errors.BagError` naming what is wrong.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Mapping

from .errors import BagError

__all__ = ["QOS_PRESETS", "INFINITE_DURATION", "qos_profiles"]

#: rosbag2's "infinite" QoS duration (2**63 - 1 ns) in metadata.yaml form
INFINITE_DURATION = MappingProxyType({"sec": 9223372036, "nsec": 854775807})
_QOS_KEYS = ("history", "depth", "reliability", "durability", "deadline", "lifespan",
             "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions")
_QOS_CHOICES = {
    "history": ("keep_last", "keep_all", "system_default", "unknown"),
    "reliability": ("reliable", "best_effort", "system_default", "best_available", "unknown"),
    "durability": ("volatile", "transient_local", "system_default", "best_available", "unknown"),
    "liveliness": ("automatic", "manual_by_topic", "system_default", "best_available",
                   "unknown"),
}
_QOS_DEFAULT = MappingProxyType({
    "history": "unknown",
    "depth": 0,
    "reliability": "reliable",
    "durability": "volatile",
    "deadline": INFINITE_DURATION,
    "lifespan": INFINITE_DURATION,
    "liveliness": "automatic",
    "liveliness_lease_duration": INFINITE_DURATION,
    "avoid_ros_namespace_conventions": False,
})
#: Named offered-QoS profiles for :meth:`msg_tools.BagWriter.add_topic`.
QOS_PRESETS: Mapping[str, Mapping[str, object]] = MappingProxyType({
    "reliable_volatile": _QOS_DEFAULT,
    "transient_local": MappingProxyType({**_QOS_DEFAULT, "durability": "transient_local"}),
    "best_effort": MappingProxyType({**_QOS_DEFAULT, "reliability": "best_effort"}),
})


def _qos_profile(spec: object) -> dict:
    """One validated offered-QoS profile from a preset name or a (partial) dict."""
    if isinstance(spec, str):
        if spec not in QOS_PRESETS:
            raise BagError(f"unknown QoS preset {spec!r}; valid presets are {sorted(QOS_PRESETS)}"
                           f" or a dict with keys from {list(_QOS_KEYS)}")
        spec = QOS_PRESETS[spec]
    if not isinstance(spec, Mapping):
        raise BagError(f"QoS must be a preset name, a dict or a list of those, got "
                       f"{type(spec).__name__} {spec!r}")
    unknown = sorted(set(spec) - set(_QOS_KEYS))
    if unknown:
        raise BagError(f"unknown QoS keys {unknown}; valid keys are {list(_QOS_KEYS)}")
    profile = {**_QOS_DEFAULT, **spec}
    for key, choices in _QOS_CHOICES.items():
        if profile[key] not in choices:
            raise BagError(f"QoS {key}={profile[key]!r} is not one of {list(choices)}")
    depth = profile["depth"]
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 0:
        raise BagError(f"QoS depth must be an integer >= 0, got {depth!r}")
    for key in ("deadline", "lifespan", "liveliness_lease_duration"):
        value = profile[key]
        if (not isinstance(value, Mapping) or set(value) != {"sec", "nsec"}
                or not all(isinstance(value[k], int) and not isinstance(value[k], bool)
                           and value[k] >= 0 for k in ("sec", "nsec"))):
            raise BagError(f"QoS {key} must be {{'sec': int >= 0, 'nsec': int >= 0}}, "
                           f"got {value!r}")
        profile[key] = {"sec": value["sec"], "nsec": value["nsec"]}
    if not isinstance(profile["avoid_ros_namespace_conventions"], bool):
        raise BagError(f"QoS avoid_ros_namespace_conventions must be a bool, got "
                       f"{profile['avoid_ros_namespace_conventions']!r}")
    return {key: profile[key] for key in _QOS_KEYS}


def qos_profiles(qos: object) -> list[dict]:
    """The validated offered-QoS profiles of a preset name, a (partial) dict or a list of
    those (one profile per publisher), each with all nine keys in one fixed order."""
    if isinstance(qos, (list, tuple)):
        return [_qos_profile(item) for item in qos]
    return [_qos_profile(qos)]
