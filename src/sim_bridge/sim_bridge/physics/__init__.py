"""The PyBullet world: robots, load, terrain, canyon, drive modules (no rclpy)."""
