"""Launch the demo with a real ROS 2 Jazzy install (``ros2 launch delay_vicsek_ros
demo.launch.py``): simulator, leader_controller, analyzer and recorder, each loading the scenario
params file (default: the package's config/demo.yaml) plus its node-only settings — what
``delay-vicsek demo`` does without ``launch``.

Arguments: ``scenario:=<name or path>`` (a packaged scenario name or any params file),
``output:=<bag directory>`` (default bags/demo), ``overwrite:=true|false`` (replace an existing
bag; default false), ``rate_hz:=<frames per second, 0 = as fast as possible>``,
``namespace:=<ns>`` (default: none; every topic then lives under /<ns>/, so several flocks can
share a domain). The arguments are checked before any node starts, as the CLI checks them
(``nodes.demo.launch_settings``): an unknown scenario, a missing or invalid params file, a bad
``overwrite`` or ``rate_hz`` stop the launch with one line (the scenario error lists the
packaged scenarios).

The launch ends when any node exits: normally when the simulator is done (after the last frame
has reached the analyzer and the recorder), or when a node dies; the other nodes then get SIGINT
(the recorder closes its bag). SIGINT and SIGTERM to ``ros2 launch`` stop the nodes the same way.
Each node is told this launch process's pid (``DELAY_VICSEK_LAUNCHER_PID``) and exits, closing
its bag, when the launch process is gone — after a SIGHUP (which ``launch`` does not handle) or a
SIGKILL. Localhost-only discovery and the domain id come from the environment
(ROS_AUTOMATIC_DISCOVERY_RANGE, ROS_DOMAIN_ID).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "delay_vicsek_ros"


def _nodes(context):
    from delay_vicsek_ros.nodes.demo import launch_settings
    from delay_vicsek_ros.nodes.runtime import launcher_env

    scenario, only = launch_settings(
        *(LaunchConfiguration(k).perform(context)
          for k in ("scenario", "output", "overwrite", "rate_hz")))
    namespace = LaunchConfiguration("namespace").perform(context)
    env = launcher_env({})                  # this process is the nodes' parent
    return [Node(package=PACKAGE, executable=name, name=name, namespace=namespace,
                 output="screen", parameters=[scenario, extra] if extra else [scenario],
                 additional_env=env, on_exit=Shutdown(reason=f"{name} exited"))
            for name, extra in only.items()]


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
