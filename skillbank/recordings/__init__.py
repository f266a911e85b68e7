"""Recordings of teaching sessions: the MCAP container, the FR3's ROS 2 bags, tabular
imports, the registry and catalogue of what is on disk, and each recording as one
trajectory table."""
