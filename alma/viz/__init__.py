"""Meshcat overlays, replays and plots."""
