"""Figures and metrics from recorded bags (plain mcap + mcap_ros2 reading, matplotlib Agg)."""
