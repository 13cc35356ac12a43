"""Locomotion planning: gaits and their schedule, footholds, the COM planner (ZMP SQP), swing, touchdown."""
