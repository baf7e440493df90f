"""ROS 2 nodes of dosoc_ros: the only package that imports rclpy."""
