"""The tasks as batched environments: unscrewing the nut, the point-mass toy, Gymnasium."""
