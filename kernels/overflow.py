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


@wp.kernel
def latch_hydroelastic_overflow_kernel(
    broad: wp.array[wp.int32],
    broad_max: int,
    subblocks_0: wp.array[wp.int32],
    subblocks_0_max: int,
    subblocks_1: wp.array[wp.int32],
    subblocks_1_max: int,
    subblocks_2: wp.array[wp.int32],
    subblocks_2_max: int,
    voxels: wp.array[wp.int32],
    voxels_max: int,
    face_contacts: wp.array[wp.int32],
    face_contacts_max: int,
    insert_failures: wp.array[wp.int32],
    # outputs
    seen: wp.array[wp.int32],
):
    """seen[0] |= 1 when a stage of Newton's hydroelastic contact counted more than its buffer
    holds, or its reduction's hashtable refused an insert: the checks Newton's own
    `verify_collision_step` only prints."""
    full = broad[0] > broad_max or subblocks_0[0] > subblocks_0_max or subblocks_1[0] > subblocks_1_max
    full = full or subblocks_2[0] > subblocks_2_max or voxels[0] > voxels_max or face_contacts[0] > face_contacts_max
    if full or insert_failures[0] > 0:
        seen[0] = 1
