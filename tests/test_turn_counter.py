import math

import numpy as np

from warp_nutbolt.evaluation.turn_counter import TurnCounter


def _pose(yaw):
    yaw = np.asarray(yaw, dtype=float)
    pose = np.zeros((len(yaw), 7))
    pose[:, 5], pose[:, 6] = np.sin(yaw / 2), np.cos(yaw / 2)
    return pose


def test_counts_unwrapped_turns_both_ways():
    counter = TurnCounter(_pose([0.0, 0.0]))
    for k in range(1, 101):  # 2.5 turns up in world 0, 1.25 turns down in world 1
        counter.update(_pose([k * 5 * math.pi / 100, -k * 2.5 * math.pi / 100]))
    assert np.allclose(counter.turns, [2.5, -1.25])
