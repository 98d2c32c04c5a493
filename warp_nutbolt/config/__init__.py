"""The frozen configurations: scene and simulation, task, training."""
