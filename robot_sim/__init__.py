"""The plant: a MuJoCo model of the wheeled ANYmal, terrain, sensors, ground truth."""
