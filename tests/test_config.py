import pytest

from warp_nutbolt.config.sim import ConfigError, HandEParams, NutBoltSpec, SdfParams, SimConfig


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"thread": "screw"}, "thread='screw'"),
        ({"worlds": 0}, "worlds=0"),
        ({"worlds": 10**7}, "worlds=10000000 must be a whole number from 1 to"),
        ({"device": "tpu"}, "device='tpu'"),
        ({"thread": "sdf", "device": "cpu"}, "use thread='helix'"),
        ({"nut_bolt": NutBoltSpec(segments_per_turn=50)}, "segments_per_turn"),
        ({"nut_bolt": NutBoltSpec(nut_across_flats=0.06)}, "nut_across_flats"),
        ({"speculative_contacts": 1}, "speculative_contacts=1"),
        ({"integrator": "rk4"}, "integrator='rk4'"),
        ({"impratio": 0.5}, "impratio=0.5"),
        ({"speculative_contacts": True, "integrator": "discrete"}, "set integrator='implicitfast' or speculative_contacts=false"),
        ({"gripper": HandEParams(stiction=True)}, "gripper.stiction=true needs integrator='discrete'"),
        ({"speculative_gap_max": -0.001}, "speculative_gap_max=-0.001"),
        ({"speculative_gap_max": float("inf")}, "speculative_gap_max=inf"),
        (
            {"thread": "sdf", "device": "cuda", "speculative_contacts": True, "sdf": SdfParams(contact_model="hydroelastic")},
            "sdf.contact_model='point' or speculative_contacts=false",
        ),
        # 64 worlds x 16,384 triangle pairs overfill Newton's sorted reduction (2^20 - 1).
        ({"thread": "sdf", "device": "cuda", "worlds": 64, "deterministic_contacts": True}, "deterministic_contacts=false"),
    ],
)
def test_errors_name_the_field(changes, field):
    with pytest.raises(ConfigError, match=field.replace("(", r"\(").replace(")", r"\)")):
        SimConfig(**changes)


def test_paper_timing():
    cfg = SimConfig()
    assert cfg.physics_dt == 1 / 120 and cfg.substeps == 6
    assert abs(cfg.policy_dt - 0.05) < 1e-12  # 20 Hz


def test_partial_nested_overrides_keep_the_other_defaults():
    from warp_nutbolt.config.task import RewardParams
    from warp_nutbolt.tasks.make_env import env_configs

    sim, task = env_configs(worlds=3, variant="peb", reward={"im_near_nut_only": True}, episode_length_range=[500, 900])
    assert task.reward.im_near_nut_only and task.variant == "peb" and sim.worlds == 3
    assert task.reward.tl_bonus == RewardParams().tl_bonus
    assert task.episode_length_range == (500, 900)  # JSON list read back as the declared tuple
    with pytest.raises(ConfigError, match=r"unknown setting\(s\) reward\.im_near_nut"):
        env_configs(reward={"im_near_nut": True})


def test_contacts_are_sorted_where_newton_can_sort_them():
    from newton._src.geometry.contact_reduction_global import CONTACT_ID_BITS

    from warp_nutbolt.config.sim import NEWTON_SORTED_TRIANGLE_PAIRS_MAX

    assert NEWTON_SORTED_TRIANGLE_PAIRS_MAX == (1 << int(CONTACT_ID_BITS)) - 1
    assert SimConfig().sorts_contacts
    assert not SimConfig(thread="sdf", device="cuda", worlds=1024).sorts_contacts
    assert SimConfig(thread="sdf", device="cuda", worlds=63, deterministic_contacts=True).sorts_contacts
    assert not SimConfig(deterministic_contacts=False).sorts_contacts
