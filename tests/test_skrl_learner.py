"""skrl's PPO as a second learner: it writes our run layout, its policy exports to ours exactly,
`eval` reads its checkpoints unchanged, and it learns the point mass about as well as ours."""

import json

import pytest
import torch

from warp_nutbolt.cli.main import main

pytest.importorskip("skrl")

BUDGET = ["--task", "point-mass", "--worlds", "64", "--rollout-steps", "16", "--seed", "0", "--no-progress", "--set", "ppo.value_clip=0"]
"""Value clipping off: there the two learners define one algorithm. With it on, skrl's value loss
is the clipped prediction's error alone where ours takes the larger of clipped and unclipped,
and skrl ends 17% behind on this task (docs/reproduction.md); that is a difference of definition,
reported, not a fault either side."""


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Both learners on the point mass at the same transitions and seed (ITERATIONS x 1024)."""
    root = tmp_path_factory.mktemp("learners")
    for name, extra in (("ours", []), ("skrl", ["--learner", "skrl"])):
        assert main(["train", *BUDGET, "--iterations", str(ITERATIONS), *extra, "--out", str(root / name)]) == 0
    return root


ITERATIONS = 100


def final_return(run) -> float:
    """Mean episode return over the last 10 iterations that ended episodes."""
    records = [json.loads(ln) for ln in (run / "metrics.jsonl").read_text().splitlines()]
    ended = [r for r in records if r["episodes"]][-10:]
    return sum(r["episode_return_mean"] * r["episodes"] for r in ended) / sum(r["episodes"] for r in ended)


def test_skrl_writes_our_run_layout_and_eval_reads_it(runs, capsys):
    run = runs / "skrl"
    config = json.loads((run / "config.json").read_text())
    assert config["learner"] == "skrl" and config["skrl"] == {"version": "2.1.1", "time_limits": "ours"}
    records = [json.loads(ln) for ln in (run / "metrics.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in records] == list(range(1, ITERATIONS + 1))
    assert records[-1]["transitions"] == ITERATIONS * 64 * 16
    assert (run / "checkpoints" / "best.pt").exists() and any((run / "tb").iterdir())
    capsys.readouterr()
    assert main(["eval", "--checkpoint", str(run / "checkpoints" / "latest.pt"), "--trials", "20", "--seed", "100000", "--out", str(run / "eval")]) == 0
    printed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    written = json.loads((run / "eval" / "eval.json").read_text())
    assert written["learner"] == "skrl" and written["trials"] == 20 and printed["success_rate"] == written["success_rate"]
    with pytest.raises(SystemExit) as info:
        main(["train", "--resume", str(run)])
    assert info.value.code == 2 and "cannot be resumed" in capsys.readouterr().err


def test_skrl_learns_the_point_mass_within_10_percent_of_ours(runs):
    ours, skrl = final_return(runs / "ours"), final_return(runs / "skrl")
    assert ours < 0 and skrl < 0  # minus distances
    assert abs(skrl - ours) <= 0.1 * abs(ours), (ours, skrl)


def test_the_exported_policy_acts_as_skrl_does(tmp_path):
    """export_policy copies skrl's actor, critic and scalers into our PPOAgent layout: the same
    observation gives the same mean action and value."""
    from skrl.envs.wrappers.torch import wrap_env

    from warp_nutbolt.config.train import TrainConfig
    from warp_nutbolt.learners.ppo.agent import PPOAgent
    from warp_nutbolt.learners.ppo.config import PPOConfig
    from warp_nutbolt.learners.skrl import _agent, export_policy
    from warp_nutbolt.tasks.gymnasium_env import WarpNutboltVectorEnv

    cfg = TrainConfig(task="point-mass", worlds=8, learner="skrl", ppo=PPOConfig(rollout_steps=4, actor_hidden=(16, 16), critic_hidden=(16, 16)))
    env = wrap_env(WarpNutboltVectorEnv(num_envs=8, task="point-mass"), wrapper="gymnasium", verbose=False)
    agent = _agent(cfg, env, tmp_path)
    obs = torch.randn(64, 7) * 3 + 1
    agent._observation_preprocessor(obs, train=True)  # give the scalers non-trivial moments
    agent._value_preprocessor(torch.randn(64, 1) * 5 - 2, train=True)
    with torch.no_grad():
        for p in [*agent.policy.parameters(), *agent.value.parameters()]:
            p.add_(0.1 * torch.randn_like(p))
    ours = PPOAgent(cfg.ppo, 7, 2, torch.device("cpu"))
    ours.load_state_dict(export_policy(agent, PPOAgent(cfg.ppo, 7, 2, torch.device("cpu"))))
    inputs = {"observations": agent._observation_preprocessor(obs)}
    with torch.no_grad():
        _, outputs = agent.policy.act(inputs, role="policy")
        value, _ = agent.value.act(inputs, role="value")
    torch.testing.assert_close(ours.act_deterministic(obs), outputs["mean_actions"], atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(ours.value(obs), agent._value_preprocessor(value, inverse=True).squeeze(-1), atol=1e-3, rtol=1e-4)
