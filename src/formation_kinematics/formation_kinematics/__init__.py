"""Virtual robot (eq. 1) and Lyapunov kinematic controller (eqs. 3-8) for leader-follower formations of car-like robots."""
