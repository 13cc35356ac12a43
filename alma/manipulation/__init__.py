"""Manipulation behaviours: gripper references (III-A), contact-force estimation, force-triggered walking, door opening."""
