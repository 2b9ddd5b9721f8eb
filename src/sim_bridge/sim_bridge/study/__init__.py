"""Studies: a scenario run many times (seeds x modes x variants), metrics, statistics, a report."""
