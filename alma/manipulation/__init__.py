"""Manipulation: gripper motion references (III-A) and contact-force estimation from joint torques (Fig. 9)."""
