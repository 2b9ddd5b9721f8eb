"""PyBullet plant for heavy car-like robots on rough terrain (owns /clock, lockstep), and rosbag2-compatible MCAP recording and replay."""
