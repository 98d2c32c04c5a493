"""Our PPO: actor and critic MLPs, GAE with the paper's time-limit variants, a KL-adaptive rate."""
