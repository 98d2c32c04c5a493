"""The warp-nutbolt command line."""
