"""Characteristic-model identification and adaptive sliding-mode inner loop (eqs. 12-20), with a PID baseline."""
