"""The recorder and player nodes (rosbag2-compatible MCAP, bytes as received)."""
