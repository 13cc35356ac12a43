"""The LCM hardware interface: codec, gate and safety, the controller side, the robot side and tools."""
