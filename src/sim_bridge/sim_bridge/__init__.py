"""PyBullet plant for heavy car-like robots (owns /clock, lockstep), rosbag2-compatible MCAP bags, scenario runs and figures; see the subpackages."""
