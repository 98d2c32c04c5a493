"""Shared fixtures: small CPU scenes; Warp's kernel cache makes every build after the first cheap."""

import warp as wp

wp.config.log_level = wp.LOG_WARNING  # no banner or module-load lines
