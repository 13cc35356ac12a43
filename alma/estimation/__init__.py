"""Estimators on what the controller measures (estimated state, measured joint torques): no Drake systems."""
