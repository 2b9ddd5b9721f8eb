"""Running scenarios: scenario files, the launcher and its monitor, bag replay."""
