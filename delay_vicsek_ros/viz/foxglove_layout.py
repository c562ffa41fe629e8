"""Write ``config/foxglove/flock.json``, the Foxglove layout for this project's bags and live
topics (run it after changing a topic name; ``tests/test_docs.py`` checks the file is current).

    python -m delay_vicsek_ros.viz.foxglove_layout [--namespace /flockA] [--out PATH]

The panel configurations are built with the typed classes of the Foxglove SDK
(``foxglove.layouts``, PyPI ``foxglove-sdk``), so every key is one the app reads; they are placed
in the app's layout file format (``configById`` + the ``layout`` mosaic tree + ``globalVariables``,
``userNodes``, ``playbackConfig``), the format of the app's *Import from file*. Topic names come
from the tables of the nodes' and the viewer's modules (one place each).
"""
from __future__ import annotations

import json
import os
import sys

__all__ = ["build", "render", "layout_path", "PLOTS"]


def layout_path() -> str:
    """``config/foxglove/flock.json`` (inside the package's config directory)."""
    from ..params import config_dir

    return os.path.join(config_dir(), "foxglove", "flock.json")

#: (panel id, quantities plotted, title): each quantity is a field name of
#: ``interface.STAMPED_FIELDS``, plotted from the recorded Vector3Stamped topic that holds it at
#: its header stamp (sim time), so the plots work on recorded bags and live alike.
PLOTS = (
    ("Plot!polarization", ("polarization",), "polarization Φ(t)"),
    ("Plot!kappa", ("kappa", "kappa_mean"), "curvature κ(t) and ⟨κ⟩"),
    ("Plot!kappa_var", ("kappa_var", "response"), "Var κ and ⟨κ⟩/σ"),
)


def _field_path(name: str) -> tuple[str, str]:
    """(topic, message path) of the stamped field ``name``: e.g. ('analysis/stamped/order',
    'vector.z') for the polarization."""
    from ..nodes.interface import STAMPED_FIELDS

    for topic, fields in STAMPED_FIELDS.items():
        if name in fields:
            return topic, "vector." + "xyz"[fields.index(name)]
    raise KeyError(f"no stamped analysis topic holds {name!r}")


def _config(model) -> dict:
    return json.loads(model.to_json())


def build(namespace: str = "/") -> dict:
    import foxglove.layouts as fl

    from .view import TOPICS

    ns = "/" + namespace.strip("/") + "/" if namespace.strip("/") else "/"

    def topic(role: str) -> str:
        return ns + TOPICS[role][0]

    three_d = fl.ThreeDeeConfig(
        follow_tf="world",
        follow_mode="follow-none",
        camera_state=fl.ThreeDeeCameraState(perspective=False, distance=40.0, phi=0.0,
                                            theta_offset=90.0, target=(0.0, 0.0, 0.0),
                                            target_offset=(8.0, 8.0, 0.0), fovy=45.0,
                                            near=0.5, far=5000.0),
        scene=fl.BaseRendererSceneSettings(background_color="#ffffff"),
        layers={"grid": fl.BaseRendererGridLayerSettings(visible=True, frame_id="world",
                                                         size=40.0, divisions=40,
                                                         color="#24242440",
                                                         position=(0.0, 0.0, -0.01))},
        topics={topic("poses"): fl.BaseRendererPosesTopicSettings(
            visible=True, type="arrow", arrow_scale=(0.5, 0.08, 0.08))},
    )
    config_by_id = {"3D!flock": _config(three_d)}
    for panel_id, roles, title in PLOTS:
        series = []
        for name in roles:
            t, path = _field_path(name)
            series.append(fl.PlotSeries(value=f"{ns}{t}.{path}", label=name, enabled=True,
                                        timestamp_method="headerStamp"))
        config_by_id[panel_id] = _config(fl.PlotConfig(paths=series, show_legend=True,
                                                       legend_display="floating",
                                                       is_synced=True))
        config_by_id[panel_id]["foxglovePanelTitle"] = title
    config_by_id["RawMessages!status"] = _config(fl.RawMessagesConfig(
        topic_path=topic("status"), expansion="all"))
    plots = [p[0] for p in PLOTS]
    layout = {
        "direction": "row",
        "splitPercentage": 55,
        "first": "3D!flock",
        "second": {
            "direction": "column",
            "splitPercentage": 75,
            "first": {"direction": "column", "splitPercentage": 33,
                      "first": plots[0],
                      "second": {"direction": "column", "first": plots[1],
                                 "second": plots[2]}},
            "second": "RawMessages!status",
        },
    }
    return {"configById": config_by_id, "layout": layout, "globalVariables": {},
            "userNodes": {}, "playbackConfig": {"speed": 1.0}}


def render(namespace: str = "/") -> str:
    return json.dumps(build(namespace), indent=2, ensure_ascii=False, sort_keys=True) + "\n"


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description="write the Foxglove layout of the flock topics")
    ap.add_argument("--namespace", default="/", help="the flock's namespace [/]")
    ap.add_argument("--out", default=None, help="output path [config/foxglove/flock.json]")
    args = ap.parse_args(argv)
    out = args.out or layout_path()
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    with open(out, "w", encoding="utf-8") as fh:
        fh.write(render(args.namespace))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
