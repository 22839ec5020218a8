"""The launcher: processes with death reports and /dev/shm cleanup, ROS domain allocation, and the
YAML launch-file runner (sm_launch)."""
