"""ALMA on Drake: articulated locomotion and manipulation for ANYmal B + Kinova Jaco2.

Bellicoso et al., "ALMA - Articulated Locomotion and Manipulation for a Torque-Controllable
Robot", ICRA 2019. Math cores are plain numpy; every subsystem is a Drake LeafSystem.
"""

__version__ = "0.1.0"
