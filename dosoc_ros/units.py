"""Unit constants shared by every layer: one definition each."""

#: Nanoseconds per second (ROS stamps and MCAP log times are integer nanoseconds).
NS_PER_S = 1_000_000_000
#: Seconds per hour (charge in ampere-hours from current in amperes and time in seconds).
S_PER_H = 3600.0
