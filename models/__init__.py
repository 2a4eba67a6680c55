"""Robot and world models: ``RobotSpec`` presets, URDF/MJCF generation, loaders, terrain."""
