"""Data-parallel PPO with torch.distributed over two real processes (gloo on the CPU)."""

import json
import os
import subprocess
import sys
import textwrap

import torch

from warp_nutbolt.learners.ppo.agent import PPOAgent
from warp_nutbolt.learners.ppo.config import PPOConfig
from warp_nutbolt.learners.ppo.storage import RolloutStorage

CFG = PPOConfig(epochs=2, minibatches=1, actor_hidden=(16,), critic_hidden=(16,), rollout_steps=4)
T, N, OBS, ACT = 4, 6, 5, 2

SCRIPT = textwrap.dedent(
    """
    import atexit, os, sys, torch
    import torch.distributed as dist
    # Registered before from_environment's own handler, so it runs after it (atexit is LIFO).
    atexit.register(lambda: open({out!r} + f"/exit{{os.environ['RANK']}}.txt", "w").write(str(dist.is_initialized())))
    sys.path.insert(0, {tests!r})
    from test_distributed import CFG, filled_storage, N
    from warp_nutbolt.learners.ppo.agent import PPOAgent
    from warp_nutbolt.learners.ppo.distributed import from_environment
    reducer, _ = from_environment("cpu")
    r, half = reducer.rank, N // 2
    torch.manual_seed(100 + r)  # ranks start from different weights: the broadcast must fix that
    agent = PPOAgent(CFG, 5, 2, torch.device("cpu"), reducer)
    storage, last = filled_storage(range(r * half, (r + 1) * half))
    agent.norm.update(storage.obs, reducer)
    stats = agent.update(storage, last, False, torch.Generator().manual_seed(0))
    torch.save({{"state": agent.state_dict(), "stats": stats}}, {out!r} + f"/rank{{r}}.pt")
    """
)


def filled_storage(worlds):
    """Columns `worlds` of one fixed synthetic rollout of N worlds."""
    g = torch.Generator().manual_seed(7)
    data = {k: torch.randn((T, N, *shape), generator=g) for k, shape in (("obs", (OBS,)), ("actions", (ACT,)), ("log_probs", ()), ("values", ()), ("rewards", ()))}
    term = torch.rand((T, N), generator=g) < 0.2
    last = torch.randn(N, generator=g)
    idx = list(worlds)
    st = RolloutStorage(T, len(idx), OBS, ACT, torch.device("cpu"))
    for k, v in data.items():
        getattr(st, k).copy_(v[:, idx])
    st.log_probs.sub_(3.0)  # plausible log-probabilities of 2-D Gaussian actions
    st.terminated.copy_(term[:, idx])
    return st, last[idx]


def torchrun(args, cwd, timeout=600):
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2", "--master-port", str(29500 + os.getpid() % 1000), *args]
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def test_two_ranks_equal_one_process_on_the_combined_batch(tmp_path):
    script = tmp_path / "rank.py"
    script.write_text(SCRIPT.format(tests=os.path.dirname(__file__), out=str(tmp_path)))
    done = torchrun([str(script)], cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    ranks = [torch.load(tmp_path / f"rank{r}.pt", weights_only=False) for r in (0, 1)]
    # Each rank ended its process group at exit, before interpreter finalisation could abort it.
    assert [(tmp_path / f"exit{r}.txt").read_text() for r in (0, 1)] == ["False", "False"]
    # Both ranks hold identical parameters after the update ...
    for k, v in ranks[0]["state"].items():
        assert torch.equal(v, ranks[1]["state"][k]), k
    # ... equal to one process's update on both halves together, from rank 0's start.
    torch.manual_seed(100)
    single = PPOAgent(CFG, OBS, ACT, torch.device("cpu"))
    storage, last = filled_storage(range(N))
    single.norm.update(storage.obs)
    stats = single.update(storage, last, False, torch.Generator().manual_seed(0))
    for k, v in single.state_dict().items():
        torch.testing.assert_close(ranks[0]["state"][k], v, rtol=1e-5, atol=1e-6, msg=k)
    assert ranks[0]["stats"]["lr"] == stats["lr"]
    assert abs(ranks[0]["stats"]["approx_kl"] - stats["approx_kl"]) < 1e-6


def test_torchrun_train_end_to_end(tmp_path):
    out = tmp_path / "run"
    base = ["-m", "warp_nutbolt", "train", "--task", "point-mass", "--variant", "ppo", "--worlds", "8", "--rollout-steps", "5", "--no-progress"]
    done = torchrun([*base, "--iterations", "2", "--out", str(out)], cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    lines = (out / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(ln)["iteration"] for ln in lines] == [1, 2]  # rank 0 alone writes
    assert json.loads(lines[-1])["transitions"] == 2 * 2 * 8 * 5  # both ranks' worlds count
    assert (out / "checkpoints" / "latest.pt").exists() and (out / "checkpoints" / "latest.rank1.pt").exists()
    done = torchrun(["-m", "warp_nutbolt", "train", "--resume", str(out), "--iterations", "3", "--no-progress"], cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    assert len((out / "metrics.jsonl").read_text().splitlines()) == 3
