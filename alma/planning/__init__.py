"""Locomotion planning: gait schedules, support polygons (ZMP constraints); footholds, COM and swing to come."""
