"""GAE and return targets against values worked out by hand (gamma 0.9, lambda 0.8)."""

import pytest
import torch

from warp_nutbolt.learners.ppo.gae import compute_gae

G, L = 0.9, 0.8
REWARDS = [1.0, 2.0, 3.0]
VALUES = [0.5, 0.4, 0.3]
LAST = 0.2
FINAL = [0.0, 0.7, 0.6]  # V(final_obs_t): what PEB bootstraps from at a time-out

# Worlds (columns): 0 no boundary, 1 truncated at t=1, 2 terminated at t=1,
# 3 terminated and truncated at t=1 (termination wins), 4 truncated at the last step t=2.
TERMINATED = [[0, 0, 0, 0, 0], [0, 0, 1, 1, 0], [0, 0, 0, 0, 0]]
TRUNCATED = [[0, 0, 0, 0, 0], [0, 1, 0, 1, 0], [0, 0, 0, 0, 1]]

# By hand: delta_2 = 3 + 0.9 * 0.2 - 0.3 = 2.88, delta_1 = 2 + 0.9 * 0.3 - 0.4 = 1.87,
# delta_0 = 1 + 0.9 * 0.4 - 0.5 = 0.86; gamma * lambda = 0.72.
# No boundary: A = [0.86 + 0.72 * 3.9436, 1.87 + 0.72 * 2.88, 2.88] = [3.699392, 3.9436, 2.88].
# Ended at t=1 without bootstrap: delta_1 = 2 - 0.4 = 1.6, A_0 = 0.86 + 0.72 * 1.6 = 2.012.
# PEB at t=1: delta_1 = 2 + 0.9 * 0.7 - 0.4 = 2.23, A_0 = 0.86 + 0.72 * 2.23 = 2.4656.
# Truncated at t=2: without bootstrap delta_2 = 3 - 0.3 = 2.7, A_1 = 1.87 + 0.72 * 2.7 = 3.814,
# A_0 = 0.86 + 0.72 * 3.814 = 3.60608; PEB delta_2 = 3 + 0.9 * 0.6 - 0.3 = 3.24,
# A_1 = 1.87 + 0.72 * 3.24 = 4.2028, A_0 = 0.86 + 0.72 * 4.2028 = 3.886016.
EXPECTED = {
    False: [[3.699392, 2.012, 2.012, 2.012, 3.60608], [3.9436, 1.6, 1.6, 1.6, 3.814], [2.88, 2.88, 2.88, 2.88, 2.7]],
    True: [[3.699392, 2.4656, 2.012, 2.012, 3.886016], [3.9436, 2.23, 1.6, 1.6, 4.2028], [2.88, 2.88, 2.88, 2.88, 3.24]],
}


def columns(values):
    return torch.tensor(values, dtype=torch.float64)[:, None].repeat(1, 5)


@pytest.mark.parametrize("peb", [False, True], ids=["ppo", "peb"])
def test_advantages_and_returns_by_hand(peb):
    adv, ret = compute_gae(
        columns(REWARDS),
        columns(VALUES),
        torch.tensor(TERMINATED, dtype=torch.bool),
        torch.tensor(TRUNCATED, dtype=torch.bool),
        columns(FINAL),
        torch.full((5,), LAST, dtype=torch.float64),
        G,
        L,
        bootstrap_truncation=peb,
    )
    expected = torch.tensor(EXPECTED[peb], dtype=torch.float64)
    torch.testing.assert_close(adv, expected, rtol=0, atol=1e-12)
    torch.testing.assert_close(ret, expected + columns(VALUES), rtol=0, atol=1e-12)


def test_peb_ignores_the_post_reset_value():
    """At a time-out PEB must not read V(s_{t+1}): that is the next episode's first state."""
    args = [columns(REWARDS), None, torch.tensor(TERMINATED, dtype=torch.bool), torch.tensor(TRUNCATED, dtype=torch.bool), columns(FINAL), torch.full((5,), LAST, dtype=torch.float64)]
    values = columns(VALUES)
    bumped = values.clone()
    bumped[2, 1] += 10.0  # world 1's first state after its reset at t=1
    a0, _ = compute_gae(args[0], values, *args[2:], G, L, bootstrap_truncation=True)
    a1, _ = compute_gae(args[0], bumped, *args[2:], G, L, bootstrap_truncation=True)
    assert a0[1, 1] == a1[1, 1] and a0[0, 1] == a1[0, 1]
