"""Under the default (progress) reward the expert, which succeeds, out-earns every behaviour that
leaves the nut where it started by at least 2x, undiscounted and at the trainer's gamma."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))

from reward_landscape import PROGRESS_FREE, play  # noqa: E402

from warp_nutbolt.config.task import RewardParams
from warp_nutbolt.learners.ppo.config import PPOConfig


def test_expert_out_earns_every_progress_free_behaviour():
    preset, gamma = RewardParams().preset, PPOConfig().gamma
    expert = play("expert", preset, worlds=1, seed=0, gamma=gamma)
    assert expert["success_rate"] == 1.0
    for name in PROGRESS_FREE:
        other = play(name, preset, worlds=1, seed=0, gamma=gamma)
        assert abs(other["nut_turns_up"]) < 0.5, f"{name} moved the nut {other['nut_turns_up']} turns"
        for key in ("return", "discounted_return"):
            # 2x a positive return; above a return <= 0 by more than 1.
            assert expert[key] > 2.0 * max(other[key], 0.0) + 1.0, f"{name}: {key} {other[key]:.1f} vs the expert's {expert[key]:.1f}"
