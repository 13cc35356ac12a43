"""The simulator side of the station: plant, sensing, disturbances, scene, door, grasps, human, ground truth."""
