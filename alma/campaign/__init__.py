"""Randomized robustness campaigns over the shipped scenarios (`alma campaign`)."""
