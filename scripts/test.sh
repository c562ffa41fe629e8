#!/usr/bin/env bash
# Set up the venv and run the whole test suite (what CI runs).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. scripts/ros_env.sh
exec .venv/bin/python -m pytest -q "$@"
