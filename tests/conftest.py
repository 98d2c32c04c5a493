"""Shared fixtures: small CPU scenes; Warp's kernel cache makes every build after the first cheap."""

import warp as wp

wp.config.quiet = True
