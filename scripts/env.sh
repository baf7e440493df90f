# Source me: the environment every demo, test and CI run uses (loopback-only DDS discovery).
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_LOG_DIR="${ROS_LOG_DIR:-${TMPDIR:-/tmp}/dosoc_ros_logs}"
export RCUTILS_COLORIZED_OUTPUT=0
