"""Stored results: checkpoints of a run's whole state and the results tables of finished run folders."""
