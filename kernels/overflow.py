"""Latch per-world overflow bits across steps, so one host check covers many steps."""

import warp as wp


@wp.kernel
def accumulate_overflow_kernel(
    overflow: wp.array[wp.int32],
    mask: int,
    # outputs
    seen: wp.array[wp.int32],
):
    """seen |= overflow & mask, per world."""
    w = wp.tid()
    seen[w] = seen[w] | (overflow[w] & mask)
