"""Whole-body control: hierarchical QP solver, tasks, controllers."""
