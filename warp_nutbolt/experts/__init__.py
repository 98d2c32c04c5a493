"""The scripted expert that unscrews the nut through the policy's interface, and its rollouts."""
