"""Trajectories for a real UR5e: export (clip + ruckig up-sampling), check, stream, replay in simulation."""
