"""Assets authored here: the UR5e, the Hand-E and the procedural ISO nut and bolt."""
