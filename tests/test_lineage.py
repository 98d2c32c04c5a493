"""Lineage: every checkpoint, policy file and eval.json says whether any ancestor learned from
the expert's actions or states, and how much training it took, through --init-from and --resume."""

import dataclasses
import json
from pathlib import Path

import torch

from warp_nutbolt.config.train import TrainConfig
from warp_nutbolt.evaluation.report import evaluate
from warp_nutbolt.io.checkpoint import load_checkpoint, policy_state, save_checkpoint
from warp_nutbolt.io.lineage import LINEAGE_FIELDS, lineage_of, run_lineage, with_progress
from warp_nutbolt.learners.ppo.config import PPOConfig
from warp_nutbolt.learners.training import make_trainer

SMALL = PPOConfig(rollout_steps=4, epochs=1, minibatches=2, actor_hidden=(16,), critic_hidden=(16,))
ROOT = Path(__file__).parents[1]


def nut_config(**kw) -> TrainConfig:
    return TrainConfig(**(dict(task="nut", variant="rt-ir", worlds=2, iterations=1, seed=4, env_overrides={"episode_length": 9}, ppo=SMALL) | kw))


def test_a_runs_flags_come_from_its_config_and_its_parent():
    plain = run_lineage({"device": "cpu", "seed": 3})
    assert plain == {"expert_actions": False, "expert_states": False, "transitions": 0, "train_seconds": 0.0, "devices": ["cpu"], "seed": 3}
    assert run_lineage({"dagger_rounds": 9})["expert_actions"] and run_lineage({"pretrain_expert_episodes": 8})["expert_actions"]
    curriculum = {"env_overrides": {"curriculum": {"stages": [0.0, 2.0], "source": "expert"}}}
    assert run_lineage(curriculum)["expert_states"] and not run_lineage(curriculum)["expert_actions"]
    parent = {"expert_actions": True, "expert_states": False, "transitions": 1000, "train_seconds": 12.5, "devices": ["cuda:0"], "seed": 1}
    child = with_progress(run_lineage({"device": "cpu", "seed": 2}, parent), transitions=64, seconds=2.0)
    assert child == {"expert_actions": True, "expert_states": False, "transitions": 1064, "train_seconds": 14.5, "devices": ["cpu", "cuda:0"], "seed": 2}


def test_training_writes_it_and_carries_it_through_init_from_resume_and_eval(tmp_path):
    first = make_trainer(nut_config(), tmp_path / "a")
    first.run(progress=False)
    parent = load_checkpoint(tmp_path / "a" / "checkpoints" / "latest.pt")
    lineage = parent["lineage"]
    assert set(lineage) == set(LINEAGE_FIELDS)
    assert lineage["transitions"] == parent["transitions"] == 2 * 4  # 2 worlds x 4 rollout steps
    assert lineage["expert_actions"] is False and lineage["expert_states"] is False and lineage["seed"] == 4
    assert lineage["devices"] == ["cpu"] and lineage["train_seconds"] > 0
    # A policy file keeps it; --init-from adds the parent's transitions and time to the child's.
    policy = tmp_path / "parent-policy.pt"
    save_checkpoint(policy, policy_state(parent), keep_previous=False)
    child = make_trainer(nut_config(seed=5, init_from=str(policy)), tmp_path / "b")
    child.run(progress=False)
    grown = load_checkpoint(tmp_path / "b" / "checkpoints" / "latest.pt")["lineage"]
    assert grown["transitions"] == 16 and grown["seed"] == 5 and grown["train_seconds"] > lineage["train_seconds"]
    # --resume continues the count from the checkpoint.
    record = json.loads((tmp_path / "b" / "config.json").read_text())
    resumed = make_trainer(dataclasses.replace(TrainConfig.from_dict(record), iterations=2), tmp_path / "b", resume=True)
    resumed.run(progress=False)
    assert load_checkpoint(tmp_path / "b" / "checkpoints" / "latest.pt")["lineage"]["transitions"] == 24
    # eval copies it into eval.json, and the table shows it.
    result = evaluate(tmp_path / "b" / "checkpoints" / "latest.pt", tmp_path / "ev", trials=1, steps=3)
    written = json.loads((tmp_path / "ev" / "eval.json").read_text())
    assert result["lineage"] == written["lineage"] and written["lineage"]["transitions"] == 24
    table = (tmp_path / "ev" / "table.md").read_text()
    assert "| Expert actions in training | no |" in table and "| Training transitions | 24 |" in table


def test_a_policy_from_before_lineage_gets_it_from_its_config_and_its_parents(tmp_path):
    """Table I's rt-ir policy (CPU) was fine-tuned from a DART imitation: an ancestor learned
    the expert's actions, which only its parent's config says. Both files are written here as
    they were before lineage existed (the released copies carry it)."""
    parent = load_checkpoint(ROOT / "docs/results/policies/dart-cpu-rt-ir.pt")
    child = load_checkpoint(ROOT / "docs/results/policies/table1-cpu-rt-ir.pt")
    for old in (parent, child):
        del old["lineage"]
    save_checkpoint(tmp_path / "parent.pt", parent)
    child["config"] = dict(child["config"], init_from=str(tmp_path / "parent.pt"))
    save_checkpoint(tmp_path / "child.pt", child)
    state = load_checkpoint(tmp_path / "child.pt")
    assert "lineage" not in state and child["config"]["ppo"].get("anchor_coef", 0) > 0 and not child["config"].get("dagger_rounds")
    lineage = lineage_of(state)
    assert lineage["expert_actions"] is True and lineage["train_seconds"] is None
    assert lineage["transitions"] == state["transitions"] + parent["transitions"]
    # The released file's own lineage says the same.
    assert load_checkpoint(ROOT / "docs/results/policies/table1-cpu-rt-ir.pt")["lineage"]["transitions"] == lineage["transitions"]
    # With its parent gone, what the ancestry learned from is unknown, not false.
    orphan = lineage_of({"config": {"init_from": "/nonexistent/parent.pt", "seed": 0}, "transitions": 10, "agent": {}})
    assert orphan["expert_actions"] is None and orphan["transitions"] is None
    assert torch.is_tensor(state["agent"]["actor.log_std"])
