"""Launch the demo with a real ROS 2 Jazzy install (``ros2 launch delay_vicsek_ros
demo.launch.py``): simulator, leader_controller, analyzer and recorder, each loading the scenario
params file (default: the package's config/demo.yaml) plus its node-only settings — what
``delay-vicsek demo`` does without ``launch``.

Arguments: ``scenario:=<name or path>`` (a file in the package's config/ or any params file),
``output:=<bag directory>`` (default bags/demo), ``overwrite:=true|false`` (replace an existing
bag; default false), ``rate_hz:=<frames per second, 0 = as fast as possible>``,
``namespace:=<ns>`` (default: none; every topic then lives under /<ns>/, so several flocks can
share a domain). The launch ends when any node exits: normally when the simulator is done
(after the last frame has reached the analyzer and the recorder), or when a node dies; the other
nodes then get SIGINT (the recorder closes its bag). Localhost-only discovery and the domain id
come from the environment (ROS_AUTOMATIC_DISCOVERY_RANGE, ROS_DOMAIN_ID).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "delay_vicsek_ros"


def _flag(text: str) -> bool:
    value = text.strip().lower()
    if value not in ("true", "false", "1", "0"):
        raise ValueError(f"launch argument overwrite:={text!r} must be true or false")
    return value in ("true", "1")


def _nodes(context):
    scenario = LaunchConfiguration("scenario").perform(context)
    if not os.path.exists(scenario):
        name = scenario if scenario.endswith(".yaml") else scenario + ".yaml"
        scenario = os.path.join(get_package_share_directory(PACKAGE), "config", name)
    output = LaunchConfiguration("output").perform(context)
    overwrite = _flag(LaunchConfiguration("overwrite").perform(context))
    rate = float(LaunchConfiguration("rate_hz").perform(context))
    namespace = LaunchConfiguration("namespace").perform(context)
    only = {
        "simulator": {"consumers": "analyzer,recorder", "wait_for_script": True,
                      "exit_on_finish": True, "rate_hz": rate, "progress_period": 1.0},
        "leader_controller": {},
        "analyzer": {"wait_for_subscribers": 1},
        "recorder": {"output": output, "overwrite": overwrite},
    }
    return [Node(package=PACKAGE, executable=name, name=name, namespace=namespace,
                 output="screen", parameters=[scenario, extra] if extra else [scenario],
                 on_exit=Shutdown(reason=f"{name} exited"))
            for name, extra in (("recorder", only["recorder"]),
                                ("analyzer", only["analyzer"]),
                                ("leader_controller", only["leader_controller"]),
                                ("simulator", only["simulator"]))]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="demo",
                              description="scenario params file or packaged config name"),
        DeclareLaunchArgument("output", default_value="bags/demo",
                              description="bag directory the recorder writes"),
        DeclareLaunchArgument("overwrite", default_value="false",
                              description="replace an existing bag directory (true/false)"),
        DeclareLaunchArgument("rate_hz", default_value="0.0",
                              description="frames per second; 0 = as fast as possible"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="namespace of the flock's nodes and topics"),
        OpaqueFunction(function=_nodes),
    ])
