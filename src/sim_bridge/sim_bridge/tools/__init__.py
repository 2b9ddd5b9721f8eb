"""Benchmarks and a demo (not needed to run the stack)."""
