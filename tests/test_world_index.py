"""A trial plays alike at any world index: world K of a batch is, bit for bit, its seed alone.

Newton's narrow phase writes a world's contacts in an order that depends on the whole batch, and
the solver's sums follow that order; `SimConfig.deterministic_contacts` sorts them. 52 worlds is
the smallest batch we found where, unsorted, the scripted expert's play parts world 51 from the
same seed alone (at step 50), so the unsorted run shows that the sorted check can fail."""

import numpy as np

from warp_nutbolt import make_env
from warp_nutbolt.experts.unscrew_expert import PushUnscrewExpert

WORLDS, STEPS, SEED = 52, 60, 700000


def first_parting_step(sorted_contacts: bool) -> int | None:
    """The first policy step after which world 51's joints differ from its seed's alone, or None."""
    last = WORLDS - 1
    settings = {"variant": "ppo", "auto_reset": False, "deterministic_contacts": sorted_contacts}
    batch = make_env(worlds=WORLDS, seed=SEED, **settings)
    alone = make_env(worlds=1, seed=SEED + last, **settings)
    expert = PushUnscrewExpert(batch)
    expert.reset()
    obs = batch.reset()
    alone.reset()
    for step in range(1, STEPS + 1):
        act = expert.act(obs)
        obs, *_ = batch.step(act)
        alone.step(act[last : last + 1].clone())
        q_batch = batch.sim.state_0.joint_q.numpy().reshape(WORLDS, -1)[last]
        if not np.array_equal(q_batch, alone.sim.state_0.joint_q.numpy()):
            return step
    return None


def test_the_last_of_52_worlds_plays_as_its_seed_alone():
    assert first_parting_step(sorted_contacts=True) is None


def test_unsorted_contacts_part_it_from_its_seed_alone():
    # What made an evaluation's trial 51 fail where its seed alone succeeded (docs/reproduction.md).
    # If a Newton release orders contacts by world, this fails: the sort may then default off.
    assert first_parting_step(sorted_contacts=False) is not None
