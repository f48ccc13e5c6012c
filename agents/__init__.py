"""Exploration policies that see only what the env observes, with SB3's ``predict`` signature."""
