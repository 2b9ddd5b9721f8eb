"""Live Foxglove connection: the running system's topics over the Foxglove WebSocket
protocol (``bridge``: pure helpers, no rclpy; ``node``: the thin node)."""
