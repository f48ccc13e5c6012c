"""Benchmarks: ``python -m bench`` prints every table (see README, "Benchmarks")."""
