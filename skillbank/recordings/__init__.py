"""Recordings of teaching sessions: ROS 2 MCAP files written and read as a franka_ros2
setup records them, and the catalogue of what is on disk."""
