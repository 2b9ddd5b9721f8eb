"""Reference trajectories for the formation leader: circle, straight line, waypoint routes with a speed profile."""
