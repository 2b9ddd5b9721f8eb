"""Figures and metrics from recorded bags (read through sim_bridge.bag, matplotlib Agg)."""
