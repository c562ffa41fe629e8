"""ament_python package for the delay Vicsek model.

ROS 2 packages (rclpy, message packages) are deliberately *not* in install_requires: on a real
ROS install they come from apt, and on the PyPI route from requirements.txt.
"""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "delay_vicsek_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["tests", "tests.*", "benchmarks"]),
    # the packages sit at the root: an editable install (scripts/setup.sh) is then a plain .pth
    # of the checkout, in setuptools' default mode (no import hook, no warning)
    package_dir={"": "."},
    package_data={PACKAGE: ["config/*.yaml", "config/foxglove/*.json"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
        (f"share/{PACKAGE}/config", glob(f"{PACKAGE}/config/*.yaml")),
    ],
    install_requires=["setuptools", "numpy", "numba", "scipy", "matplotlib", "mcap",
                      "mcap-ros2-support", "rosbags", "pyyaml", "tqdm", "av"],
    zip_safe=False,
    maintainer="delay_vicsek_ros developers",
    maintainer_email="dev@delay-vicsek.invalid",
    description="Delay Vicsek model: engine, ROS 2 nodes, MCAP bags, paper reproduction",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [
            "delay-vicsek = delay_vicsek_ros.cli:main",
            "simulator = delay_vicsek_ros.nodes.simulator:main",
            "leader_controller = delay_vicsek_ros.nodes.leader_controller:main",
            "analyzer = delay_vicsek_ros.nodes.analyzer:main",
            "recorder = delay_vicsek_ros.nodes.recorder:main",
        ],
    },
)
