"""Which episodes judge the start-state curriculum: only those that started at its current stage.

Episodes run hundreds of policy steps, so the episodes that end in the iteration the curriculum
advances (and for a whole episode length after it) started at the stage before. Judged on
them, a curriculum moves on again before one episode of the new stage has ended: the GPU run
of 2026-12-17 reached stage 3 on episodes that had started at stage 1 (docs/results.md).
Each world therefore carries the stage (its most turns to go) its episode started at, and an
ended episode counts toward the current stage only if that is the current one.
"""

import warp as wp

from warp_nutbolt.kernels.episode import SUCCESS

STAGE_EPISODES = 0
STAGE_SUCCESSES = 1
STAGE_LOG_SLOTS = 2
"""Slots of the stage log: episodes that ended having started at the current stage, and those of
them that succeeded at some step."""


@wp.kernel
def count_stage_episodes_kernel(
    done: wp.array[wp.int32],
    metrics: wp.array2d[float],
    stage_turns: wp.array[float],
    episode_stage_turns: wp.array[float],
    succeeded: wp.array[wp.int32],
    stage_log: wp.array[wp.int32],
):
    """After the step's episode bookkeeping, before the resets: latch success, count the ended
    episodes of the current stage."""
    w = wp.tid()
    if metrics[w, SUCCESS] > 0.5:
        succeeded[w] = 1
    if done[w] != 0 and episode_stage_turns[w] == stage_turns[0]:
        wp.atomic_add(stage_log, STAGE_EPISODES, 1)
        if succeeded[w] != 0:
            wp.atomic_add(stage_log, STAGE_SUCCESSES, 1)


@wp.kernel
def tag_started_episodes_kernel(
    reset: wp.array[wp.int32],
    stage_turns: wp.array[float],
    episode_stage_turns: wp.array[float],
    succeeded: wp.array[wp.int32],
):
    """Each world reset now starts an episode at the current stage, not yet successful."""
    w = wp.tid()
    if reset[w] != 0:
        episode_stage_turns[w] = stage_turns[0]
        succeeded[w] = 0
