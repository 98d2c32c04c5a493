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


@wp.kernel
def latch_reduction_overflow_kernel(
    contact_counters: wp.array[wp.int32],
    # outputs
    seen: wp.array[wp.int32],
):
    """seen[0] |= 1 when Newton's global contact reduction dropped candidates this pass
    (slot 2 of `Contacts.contact_counters`); it covers all worlds at once."""
    if contact_counters[2] != 0:
        seen[0] = 1
