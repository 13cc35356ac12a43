"""Manipulation: gripper motion references (III-A), contact-force estimation from joint torques
(Fig. 9), force-triggered walking (Fig. 6), door opening by commanded force (Figs. 7/9), and the
sim-only parts of those experiments (a human, grasps, a parametric door)."""
