#!/usr/bin/env bash
# Set up the venv and run the main job: a paper scenario (collective turn behind a leader,
# Figs. 1-2, τ = 5) simulated, recorded to an MCAP bag, printed and plotted.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. scripts/ros_env.sh
.venv/bin/delay-vicsek run collective_turn --set delay=5 --out runs/collective_turn_tau5 --force "$@"
