"""What learns: our PPO, imitation of the expert, skrl's PPO, and the training entry point."""
