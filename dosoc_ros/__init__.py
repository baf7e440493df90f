"""dosoc_ros: DO-EKFRes state-of-charge estimation, a ROS-free core with ROS 2 nodes around it."""

__version__ = "0.1.0"
