"""Files a run writes and reads: checkpoints, episodes, lineage, exported policies, locks."""
