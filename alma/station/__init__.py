"""Stations: the simulated robot (MultibodyPlant) or the hardware interface, one port contract."""
