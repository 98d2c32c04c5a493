"""Which episodes judge the start-state curriculum: only those that started at its current stage.

Episodes run hundreds of policy steps, so the episodes that end in the iteration the curriculum
advances (and for a whole episode length after it) started at the stage before. Judged on
them, a curriculum moves on again before one episode of the new stage has ended, as a GPU run
did (docs/reproduction.md).
Each world therefore carries the stage (its most turns to go) its episode started at, and an
ended episode counts toward the current stage only if that is the current one.

The counts are kept by the state an episode started in, as seen after its first step (the nut
already off the thread, as the thread model says; on it and gripped by both fingers; on it and
not gripped), because a
stage's success can come from its easy starts alone (the nut already free, carried to C).
"""

import warp as wp

from warp_nutbolt.kernels.episode import GRASPED, PAPER_START_KIND, SUCCESS

START_KINDS = ("off_thread", "held", "not_held", "paper_start")
"""Where an episode started: one of the expert's states, by what it was after the first step, or
the paper's start (tagged by the reset)."""
BANK_START_KINDS = START_KINDS[:3]
"""The kinds of a start drawn from the expert's states."""
START_KIND_LABELS = {"off_thread": "nut off the thread", "held": "nut held on the thread", "not_held": "nut not held, on the thread"}
"""The expert-state kinds as eval.json's `by_start_state` names them."""
ON_THREAD_KINDS = ("held", "not_held", "paper_start")
assert START_KINDS.index("paper_start") == PAPER_START_KIND
UNKNOWN_START_KIND = wp.constant(-1)
"""A world's start kind from its reset until its first step classifies it (the paper's start is
tagged at the reset instead): what marks an episode's first step, whatever its step counter."""
OFF_THREAD = wp.constant(0)
HELD = wp.constant(1)
NOT_HELD = wp.constant(2)
STAGE_SLOTS = ("episodes", "successes")
"""Per start kind: episodes that ended having started at the current stage, and those of them
that succeeded at some step. The stage log is [len(START_KINDS) * len(STAGE_SLOTS)] int32,
kind-major."""
STAGE_LOG_SIZE = len(START_KINDS) * len(STAGE_SLOTS)
SLOTS_PER_KIND = wp.constant(len(STAGE_SLOTS))


@wp.kernel
def count_stage_episodes_kernel(
    done: wp.array[wp.int32],
    metrics: wp.array2d[float],
    engaged: wp.array[wp.int32],
    stage_turns: wp.array[float],
    episode_stage_turns: wp.array[float],
    start_kind: wp.array[wp.int32],
    succeeded: wp.array[wp.int32],
    stage_log: wp.array[wp.int32],
):
    """After the step's episode bookkeeping, before the resets: note where an episode began
    (at its first step), latch success, count the ended episodes of the current stage.

    The first step is told by the kind still being UNKNOWN_START_KIND (set at the reset), not by
    the step counter: an episode started at the expert's own step (`curriculum.expert_time`) or
    staggered into its time limit never has step 1, and keyed on the counter none of its
    episodes was counted, so such a curriculum never left stage 0 (docs/reproduction.md)."""
    w = wp.tid()
    if start_kind[w] == UNKNOWN_START_KIND:
        kind = NOT_HELD
        if engaged[w] == 0:
            kind = OFF_THREAD
        elif metrics[w, GRASPED] > 0.5:
            kind = HELD
        start_kind[w] = kind
    if metrics[w, SUCCESS] > 0.5:
        succeeded[w] = 1
    if done[w] != 0 and episode_stage_turns[w] == stage_turns[0] and start_kind[w] >= 0:
        slot = start_kind[w] * SLOTS_PER_KIND
        wp.atomic_add(stage_log, slot, 1)
        if succeeded[w] != 0:
            wp.atomic_add(stage_log, slot + 1, 1)


@wp.kernel
def tag_started_episodes_kernel(
    reset: wp.array[wp.int32],
    stage_turns: wp.array[float],
    episode_stage_turns: wp.array[float],
    start_kind: wp.array[wp.int32],
    succeeded: wp.array[wp.int32],
):
    """Each world reset now starts an episode at the current stage, not yet successful, its
    start kind unknown until the reset (the paper's start) or its first step."""
    w = wp.tid()
    if reset[w] != 0:
        episode_stage_turns[w] = stage_turns[0]
        start_kind[w] = UNKNOWN_START_KIND
        succeeded[w] = 0
