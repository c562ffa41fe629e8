#!/usr/bin/env bash
# Set up the venv and run the main job: the four ROS 2 nodes (simulator, leader_controller,
# analyzer, recorder) as separate processes on the default scenario (config/demo.yaml: biased
# leaders, linear response), recorded to an MCAP bag, then analysed from the bag and plotted.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. scripts/ros_env.sh
.venv/bin/delay-vicsek demo --out runs/demo --force "$@"
