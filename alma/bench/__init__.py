"""Benchmarks that print numbers and never pass or fail: the closed loop, the WBC tick, the planner (`alma bench`)."""
