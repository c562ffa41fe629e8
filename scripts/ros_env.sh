# Sourced by the scripts: every ROS process talks over loopback only, on a domain of its own.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
  # 1..100, derived from the PID so that concurrent runs do not share a domain
  export ROS_DOMAIN_ID=$(( ($$ % 100) + 1 ))
fi
