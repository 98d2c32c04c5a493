"""System identification of the arm from joint logs: a vectorised particle swarm and a gradient path."""
