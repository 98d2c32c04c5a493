"""Warp's informational messages (its banner and a line per kernel module it loads) are for
debugging Warp; someone building our env sees none of them unless they ask (`verbose=True`)."""

from __future__ import annotations


def quiet_warp(verbose: bool = False) -> None:
    """Show Warp's info messages with `verbose`, else only its warnings and errors. A level the
    caller set above info (warnings only, or less) is kept either way."""
    import warp as wp

    if verbose:
        wp.config.log_level = min(wp.config.log_level, wp.LOG_INFO)
    else:
        wp.config.log_level = max(wp.config.log_level, wp.LOG_WARNING)
