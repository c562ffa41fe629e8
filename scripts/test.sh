#!/usr/bin/env bash
# Set up the venv and run the whole test suite (what CI runs).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# The Foxglove server's end-to-end test drives a headless Chromium; it skips without one. As root
# with apt-get (CI), install Debian's chromium once (about 3 min, 130 packages) so that CI runs
# it; DELAY_VICSEK_INSTALL_CHROMIUM=0 skips this. A failed install never stops the tests.
if [ "${DELAY_VICSEK_INSTALL_CHROMIUM:-1}" != 0 ] && [ "$(id -u)" = 0 ] && \
    command -v apt-get >/dev/null && ! command -v chromium >/dev/null; then
  echo "test.sh: installing Debian's chromium for the headless browser test" >&2
  { timeout 900 apt-get update -qq && DEBIAN_FRONTEND=noninteractive timeout 900 \
      apt-get install -y -qq chromium; } >/dev/null 2>&1 || \
    echo "test.sh: chromium could not be installed; the browser test will skip" >&2
fi
. scripts/ros_env.sh
exec .venv/bin/python -m pytest -q "$@"
