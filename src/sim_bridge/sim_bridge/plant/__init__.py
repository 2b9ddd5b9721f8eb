"""The plant node (owner of /clock), its lockstep bookkeeping, parameters and message conversions."""
