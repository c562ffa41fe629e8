"""Write the Foxglove layouts of this project (run it after changing a topic name; the tests
check the files are current):

* ``config/foxglove/flock.json`` (:func:`build`): bags (and a live graph through
  foxglove_bridge): the recorded topics;
* ``config/foxglove/flock_live.json`` (:func:`build_live`): a running flock through the
  project's own server (``nodes/foxglove_server.py``): its scene, the same plots, a Publish panel
  for ``leader/kick`` and a Teleop panel for ``leader/cmd_vel``.

    python -m delay_vicsek_ros.viz.foxglove_layout [--namespace /flockA] [--out PATH]
        [--live-out PATH]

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

__all__ = ["build", "render", "layout_path", "build_live", "render_live", "live_layout_path",
           "PLOTS", "KICK", "TELEOP_RATES"]


def layout_path() -> str:
    """``config/foxglove/flock.json`` (inside the package's config directory)."""
    from ..params import config_dir

    return os.path.join(config_dir(), "foxglove", "flock.json")


def live_layout_path() -> str:
    """``config/foxglove/flock_live.json`` (inside the package's config directory)."""
    from ..params import config_dir

    return os.path.join(config_dir(), "foxglove", "flock_live.json")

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
    """The layout for bags (and a live graph through foxglove_bridge)."""
    import foxglove.layouts as fl

    from .view import TOPICS

    ns = _ns(namespace)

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
    config_by_id = {"3D!flock": _config(three_d), **_plots_and_status(ns)}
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


def _ns(namespace: str) -> str:
    return "/" + namespace.strip("/") + "/" if namespace.strip("/") else "/"


def _plots_and_status(ns: str) -> dict:
    """The panels both layouts share: the plots of :data:`PLOTS` and the status messages."""
    import foxglove.layouts as fl

    from .view import TOPICS

    out = {}
    for panel_id, roles, title in PLOTS:
        series = []
        for name in roles:
            t, path = _field_path(name)
            series.append(fl.PlotSeries(value=f"{ns}{t}.{path}", label=name, enabled=True,
                                        timestamp_method="headerStamp"))
        out[panel_id] = _config(fl.PlotConfig(paths=series, show_legend=True,
                                              legend_display="floating", is_synced=True))
        out[panel_id]["foxglovePanelTitle"] = title
    out["RawMessages!status"] = _config(fl.RawMessagesConfig(
        topic_path=ns + TOPICS["status"][0], expansion="all"))
    return out


#: the Publish panel's preset: a kick of this many rad on leader/kick
KICK = 0.5
#: the Teleop panel's buttons: (button, angular.z in rad/s) on leader/cmd_vel
TELEOP_RATES = (("left", 0.05), ("right", -0.05), ("up", 0.2), ("down", -0.2))


def build_live(namespace: str = "/") -> dict:
    """The layout for the project's Foxglove server (``nodes/foxglove_server.py``)."""
    import foxglove.layouts as fl

    from ..nodes.interface import LEADER_CMD_VEL, LEADER_KICK, TOPICS as ROS_TOPICS
    from .foxglove_scene import FLOCK_CENTRE, SCENE

    ns = _ns(namespace)
    three_d = fl.ThreeDeeConfig(
        follow_tf=FLOCK_CENTRE,
        follow_mode="follow-position",
        camera_state=fl.ThreeDeeCameraState(perspective=False, distance=40.0, phi=0.0,
                                            theta_offset=90.0, target=(0.0, 0.0, 0.0),
                                            target_offset=(0.0, 0.0, 0.0), fovy=45.0,
                                            near=0.5, far=5000.0),
        scene=fl.BaseRendererSceneSettings(background_color="#ffffff"),
        layers={"grid": fl.BaseRendererGridLayerSettings(visible=True, frame_id="world",
                                                         size=200.0, divisions=200,
                                                         color="#24242440",
                                                         position=(0.0, 0.0, -0.01))},
        topics={ns + SCENE: fl.BaseRendererSceneUpdateTopicSettings(visible=True)},
    )
    publish = _config(fl.PublishConfig(
        topic_name=ns + LEADER_KICK, datatype=ROS_TOPICS[LEADER_KICK].type,
        value=json.dumps({"data": KICK}), button_text=f"kick the leaders by {KICK} rad",
        advanced_view=True))
    buttons = {f"{b}_button": fl.TeleopButton(field="angular-z", value=v)
               for b, v in TELEOP_RATES}
    teleop = _config(fl.TeleopConfig(topic=ns + LEADER_CMD_VEL, publish_rate=10.0,
                                     stop_button=fl.TeleopButton(field="angular-z", value=0.0),
                                     auto_send_stop_on_release=False, **buttons))
    config_by_id = {"3D!flock": _config(three_d), **_plots_and_status(ns),
                    "Publish!kick": publish, "Teleop!leader": teleop}
    config_by_id["Publish!kick"]["foxglovePanelTitle"] = "kick (leader/kick)"
    config_by_id["Teleop!leader"]["foxglovePanelTitle"] = "turn (leader/cmd_vel, rad/s)"
    plots = [p[0] for p in PLOTS]
    layout = {
        "direction": "row",
        "splitPercentage": 55,
        "first": "3D!flock",
        "second": {
            "direction": "column",
            "splitPercentage": 60,
            "first": {"direction": "column", "splitPercentage": 33,
                      "first": plots[0],
                      "second": {"direction": "column", "first": plots[1],
                                 "second": plots[2]}},
            "second": {"direction": "column", "splitPercentage": 60,
                       "first": {"direction": "row", "first": "Publish!kick",
                                 "second": "Teleop!leader"},
                       "second": "RawMessages!status"},
        },
    }
    return {"configById": config_by_id, "layout": layout, "globalVariables": {},
            "userNodes": {}, "playbackConfig": {"speed": 1.0}}


def render(namespace: str = "/") -> str:
    return json.dumps(build(namespace), indent=2, ensure_ascii=False, sort_keys=True) + "\n"


def render_live(namespace: str = "/") -> str:
    return json.dumps(build_live(namespace), indent=2, ensure_ascii=False,
                      sort_keys=True) + "\n"


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description="write the Foxglove layouts of the flock topics")
    ap.add_argument("--namespace", default="/", help="the flock's namespace [/]")
    ap.add_argument("--out", default=None, help="bag layout [config/foxglove/flock.json]")
    ap.add_argument("--live-out", default=None,
                    help="live layout [config/foxglove/flock_live.json]")
    args = ap.parse_args(argv)
    for out, text in ((args.out or layout_path(), render(args.namespace)),
                      (args.live_out or live_layout_path(), render_live(args.namespace))):
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
        with open(out, "w", encoding="utf-8") as fh:
            fh.write(text)
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
