"""The training loop: rollouts from the batched env, PPO updates, logs and atomic checkpoints.

One host synchronisation per iteration (the logged numbers); everything per step stays on the
env's device. A run directory holds config.json, metrics.jsonl (one object per iteration),
tb/ (TensorBoard events) and checkpoints/ (latest.pt, best.pt and, with snapshot_every, one
iteration-NNNNNN.pt every so many iterations). A checkpoint holds the learner, the optimiser,
every random generator and the env's own device state, so `resume` continues the run exactly
where it stopped.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from pathlib import Path

import torch

from warp_nutbolt.io.atomic_write import write_text_atomic
from warp_nutbolt.io.checkpoint import load_resumable, save_checkpoint, saved_arrays
from warp_nutbolt.io.lineage import with_progress
from warp_nutbolt.learners.ppo.agent import PPOAgent
from warp_nutbolt.learners.ppo.anchor import PolicyAnchor
from warp_nutbolt.learners.ppo.config import LoopConfig, PPOConfig
from warp_nutbolt.learners.ppo.distributed import Reducer
from warp_nutbolt.learners.ppo.run_summary import read_metrics
from warp_nutbolt.learners.ppo.stop_request import StopRequest
from warp_nutbolt.learners.ppo.storage import RolloutStorage
from warp_nutbolt.learners.ppo.vec_env import VecEnv

PHASE_METRICS = ("in_box", "grasped", "lifted", "turns_to_go")
"""Per-step env metrics averaged over each iteration's transitions (metrics.jsonl: phase/NAME)."""

TIMING_FIELDS = ("transitions_per_s", "rollout_s", "update_s", "update_fraction")
"""Fields that depend on the machine's speed, not on the run (left out of determinism checks)."""


def snapshot_path(run: Path, iteration: int) -> Path:
    """Where a run keeps its checkpoint of one iteration (LoopConfig.snapshot_every)."""
    return run / "checkpoints" / f"iteration-{iteration:06d}.pt"


def without_timing(records: list[dict]) -> list[dict]:
    """Metrics records less their machine-speed fields: what two runs of one config share."""
    return [{k: v for k, v in r.items() if k not in TIMING_FIELDS} for r in records]


class EpisodeTracker:
    """Per-world running episode sums on device, folded into per-iteration totals at episode ends."""

    def __init__(self, worlds: int, device: torch.device):
        self.ret = torch.zeros(worlds, device=device)
        self.length = torch.zeros(worlds, dtype=torch.int64, device=device)
        self.succeeded = torch.zeros(worlds, dtype=torch.bool, device=device)
        self.separated_at = torch.full((worlds,), -1, dtype=torch.int64, device=device)
        self.clear_totals()

    def clear_totals(self) -> None:
        d = self.ret.device
        self.totals = {
            k: torch.zeros((), dtype=torch.float64, device=d)
            for k in ("episodes", "return", "successes", "separated", "separation_steps")
        }

    def record(self, reward, done, success=None, separated=None) -> None:
        self.ret += reward
        self.length += 1
        if success is not None:
            self.succeeded |= success > 0
        if separated is not None:
            first = (separated > 0) & (self.separated_at < 0)
            self.separated_at = torch.where(first, self.length, self.separated_at)
        t, dd = self.totals, done.to(torch.float64)
        t["episodes"] += dd.sum()
        t["return"] += (self.ret.to(torch.float64) * dd).sum()
        t["successes"] += (self.succeeded & done).sum()
        sep = done & (self.separated_at >= 0)
        t["separated"] += sep.sum()
        t["separation_steps"] += (self.separated_at * sep).sum()
        keep = ~done
        self.ret *= keep
        self.length *= keep
        self.succeeded &= keep
        self.separated_at = torch.where(done, -1, self.separated_at)

    def state(self) -> dict:
        return {"ret": self.ret, "length": self.length, "succeeded": self.succeeded, "separated_at": self.separated_at}

    def load(self, state: dict) -> None:
        for k, v in state.items():
            getattr(self, k).copy_(v)


def iteration_record(iteration: int, transitions: int, batch: int, wall: float, rollout_s: float, totals: dict, policy_dt: float) -> dict:
    """The fields of metrics.jsonl that every learner writes alike: counts, timing, and the
    episodes that ended in the iteration (`totals`: EpisodeTracker's, as floats)."""
    episodes = int(totals["episodes"])
    return {
        "iteration": iteration,
        "transitions": transitions,
        "transitions_per_s": batch / wall,
        "rollout_s": rollout_s,
        "update_s": wall - rollout_s,
        "update_fraction": (wall - rollout_s) / wall,
        "episodes": episodes,
        "episode_return_mean": totals["return"] / episodes if episodes else None,
        "success_rate": totals["successes"] / episodes if episodes else None,
        "separation_time_mean": totals["separation_steps"] * policy_dt / totals["separated"] if totals["separated"] else None,
        "separated_rate": totals["separated"] / episodes if episodes else None,
    }


def open_tensorboard(out: Path):
    """A tensorboardX writer into out/tb, or None (saying so) where tensorboardX is missing: an
    offline machine without it still trains; metrics.jsonl has every number."""
    try:
        from tensorboardX import SummaryWriter
    except ImportError:
        print("warp-nutbolt: tensorboardX is not installed; no TensorBoard events (metrics.jsonl has them all)", file=sys.stderr)
        return None
    return SummaryWriter(logdir=str(Path(out) / "tb"))


def write_scalars(writer, record: dict, step: int) -> None:
    """Every number of an iteration's record as a TensorBoard scalar at `step` transitions."""
    if writer is not None:
        for k, v in record.items():
            if isinstance(v, (int, float)) and k != "iteration":
                writer.add_scalar(k, v, step)


class Trainer:
    """PPO on an env it is handed (any `VecEnv`, learners/ppo/vec_env.py); learners/training.py composes the two.

    `run_record` is what the checkpoints carry as "config" (the run's whole configuration, opaque
    here) so that an evaluation or a resume can rebuild the env."""

    def __init__(
        self, env: VecEnv, ppo: PPOConfig, loop: LoopConfig, out: Path, run_record: dict, reducer=None, resume: bool = False,
        lineage: dict | None = None,
    ):  # fmt: skip
        """`lineage`: where the run's policy came from as it starts (warp_nutbolt/io/lineage.py);
        checkpoints carry it with this run's transitions and training time added."""
        self.env, self.ppo, self.loop, self.out, self.run_record = env, ppo, loop, Path(out), run_record
        self.lineage_start = lineage
        self.train_seconds = 0.0
        """Wall time [s] this run has trained (PPO iterations, and imitation where learners/training.py adds it)."""
        self.reducer = reducer or Reducer()
        self.rank = self.reducer.rank
        torch.manual_seed(loop.seed + self.rank)
        self.device = env.torch_device
        self.agent = PPOAgent(ppo, env.obs_dim, env.action_dim, self.device, self.reducer)
        self.storage = RolloutStorage(ppo.rollout_steps, env.num_worlds, env.obs_dim, env.action_dim, self.device)
        self.generator = torch.Generator().manual_seed(loop.seed)
        self.tracker = EpisodeTracker(env.num_worlds, self.device)
        self.iteration, self.transitions, self.best = 0, 0, -math.inf
        self.counters: dict = {}
        self.worlds_restarted = False  # set by a resume whose checkpoint holds no per-world state
        self.obs = env.reset()
        if resume:
            self._load(self.out / "checkpoints" / "latest.pt")

    # --- one iteration ------------------------------------------------------------------------

    def _rollout(self) -> dict:
        env, agent, st, boot = self.env, self.agent, self.storage, self.loop.bootstrap_truncation
        term_sums, metric_sums = {}, {}
        obs = self.obs
        for t in range(st.steps):
            actions, log_probs, values = agent.act(obs)
            st.obs[t].copy_(obs)
            st.actions[t] = actions
            st.log_probs[t] = log_probs
            st.values[t] = values
            obs, reward, terminated, truncated, extras = env.step(actions)
            st.rewards[t] = reward
            st.terminated[t] = terminated
            st.truncated[t] = truncated
            if boot:
                st.final_values[t] = agent.value(extras.final_obs)
            metrics = extras.metrics
            self.tracker.record(reward, terminated | truncated, metrics.get("success"), metrics.get("separated"))
            for name, term in extras.reward_terms.items():
                term_sums[name] = term_sums.get(name, 0.0) + term.sum()
            for name in PHASE_METRICS:
                if name in metrics:
                    metric_sums[name] = metric_sums.get(name, 0.0) + metrics[name].sum()
        self.obs, self.counters = obs, extras.counters
        return term_sums, metric_sums

    def _summed_over_ranks(self, sums: dict) -> dict:
        """Per-iteration device sums as floats, every rank's added (one all-reduce, one copy)."""
        if not sums:
            return sums
        reduced = self.reducer.sum_(torch.stack([v.to(torch.float64) for v in sums.values()]))
        return dict(zip(sums, reduced.tolist()))

    def iterate(self) -> dict:
        st = self.storage
        self.tracker.clear_totals()
        start = time.perf_counter()
        term_sums, metric_sums = self._rollout()
        last_values = self.agent.value(self.obs)
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)
        rollout_s = time.perf_counter() - start
        fit_actor = self.iteration >= self.ppo.critic_warmup_iterations
        stats = self.agent.update(st, last_values, self.loop.bootstrap_truncation, self.generator, fit_actor)
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)
        wall = time.perf_counter() - start
        batch = st.steps * st.worlds * self.reducer.world_size
        self.iteration += 1
        self.transitions += batch
        totals = self.reducer.sum_(torch.stack(list(self.tracker.totals.values())))
        t = dict(zip(self.tracker.totals, totals.tolist()))
        term_sums, metric_sums = self._summed_over_ranks(term_sums), self._summed_over_ranks(metric_sums)
        record = {
            **iteration_record(self.iteration, self.transitions, batch, wall, rollout_s, t, self.env.policy_dt),
            "reward_mean": float(self.reducer.mean_(st.rewards.mean().clone())),
            **stats,
        }
        for name, total in term_sums.items():
            record[f"reward_term_mean/{name}"] = float(total) / batch
        for name, total in metric_sums.items():
            record[f"phase/{name}"] = float(total) / batch
        record.update(self.env.end_iteration(record["episodes"], record["success_rate"], self.reducer.sum_))
        counters = self.counters
        if counters:  # one device-to-host copy for all of them
            for name, count in zip(counters, torch.stack(list(counters.values())).tolist()):
                record[f"log/{name}"] = int(count)
        return record

    # --- the run --------------------------------------------------------------------------------

    def run(self, progress: bool = True) -> list[dict]:
        from tqdm import tqdm

        records = []
        lead = self.rank == 0  # rank 0 alone writes logs and the learner's checkpoints
        writer = open_tensorboard(self.out) if lead else None
        bar = tqdm(
            total=self.loop.iterations,
            initial=self.iteration,
            disable=not (progress and lead),
            unit="it",
            desc=self.loop.label,
        )
        self.interrupted = False
        try:
            with StopRequest() as stop, open(self.out / "metrics.jsonl", "a") if lead else open(os.devnull, "w") as log:
                while self.iteration < self.loop.iterations:
                    started = time.perf_counter()
                    rec = self.iterate()
                    self.train_seconds += time.perf_counter() - started
                    records.append(rec)
                    log.write(json.dumps(rec) + "\n")
                    log.flush()
                    write_scalars(writer, rec, self.transitions)
                    ret = rec["episode_return_mean"]
                    if ret is not None and ret > self.best:
                        self.best = ret
                        self._save(self.out / "checkpoints" / "best.pt")
                    # Every rank must stop after the same iteration (the update all-reduces).
                    self.interrupted = stop.requested
                    if self.reducer.world_size > 1:
                        self.interrupted = bool(self.reducer.sum_(torch.tensor([float(stop.requested)], device=self.device)).item())
                    if self.iteration % self.loop.checkpoint_every == 0 or self.iteration == self.loop.iterations or self.interrupted:
                        self._save(self.out / "checkpoints" / "latest.pt")
                    if self.loop.snapshot_every and self.iteration % self.loop.snapshot_every == 0:
                        self._save(snapshot_path(self.out, self.iteration))
                    bar.update(1)
                    # The last iteration's values; the final JSON pools the whole run (run_summary.py).
                    bar.set_postfix(
                        last_it_return=f"{ret:.1f}" if ret is not None else "-",
                        last_it_success=rec["success_rate"],
                        last_it_tps=f"{rec['transitions_per_s']:.0f}",
                    )
                    if self.interrupted:
                        break
        finally:
            bar.close()
            if writer is not None:
                writer.close()
        return records

    # --- checkpoints ----------------------------------------------------------------------------

    def save_latest(self) -> None:
        """checkpoints/latest.pt as it stands (e.g. after imitation, before the first iteration)."""
        self._save(self.out / "checkpoints" / "latest.pt")

    def _save(self, path: Path) -> None:
        """Rank 0 writes the learner; every rank writes its own worlds' state beside it."""
        if self.rank != 0:
            path = path.with_name(f"{path.stem}.rank{self.rank}{path.suffix}")
        state = {
            "config": self.run_record,
            "iteration": self.iteration,
            "transitions": self.transitions,
            "best": self.best,
            "agent": self.agent.state_dict(),
            "optimizer": self.agent.optimizer.state_dict(),
            "lr": self.agent.schedule.lr,
            "anchor": self.agent.anchor.state() if self.agent.anchor is not None else None,
            "torch_rng": torch.get_rng_state(),
            "cuda_rng": torch.cuda.get_rng_state(self.device) if self.device.type == "cuda" else None,
            "generator": self.generator.get_state(),
            "tracker": {k: v.clone() for k, v in self.tracker.state().items()},
            "env": saved_arrays(self.env.state_arrays()),
            "train_seconds": self.train_seconds,
        }
        if self.lineage_start is not None:
            state["lineage_start"] = self.lineage_start
            state["lineage"] = with_progress(self.lineage_start, self.transitions, self.train_seconds)
        save_checkpoint(path, state, keep_previous=path.name == "latest.pt")

    def _load(self, path: Path) -> None:
        if self.rank != 0:
            path = path.with_name(f"{path.stem}.rank{self.rank}{path.suffix}")
        # Read to host: the RNG states must stay CPU ByteTensors (mapping them to CUDA breaks
        # set_rng_state); load_state_dict and copy_ move the rest onto the learner's device.
        state = load_resumable(path)
        self.iteration, self.transitions, self.best = state["iteration"], state["transitions"], state["best"]
        self.train_seconds = float(state.get("train_seconds", 0.0))
        if state.get("lineage_start") is not None:  # the run's own start, not a rebuilt one
            self.lineage_start = state["lineage_start"]
        self.agent.load_state_dict(state["agent"])
        self.agent.load_optimizer(state["optimizer"], state["lr"])
        if state.get("anchor") is not None:
            self.agent.anchor = PolicyAnchor(self.agent.actor, state["anchor"])
        torch.set_rng_state(state["torch_rng"])
        if state["cuda_rng"] is not None:
            torch.cuda.set_rng_state(state["cuda_rng"], self.device)
        self.generator.set_state(state["generator"])
        if state.get("env_worlds_left_out"):
            # A portable checkpoint (checkpoint.portable_resume_state): the worlds keep the reset
            # they just had, and their episodes count from there.
            print(f"warp-nutbolt: {path} holds no per-world state; the worlds start new episodes", file=sys.stderr)
            self.worlds_restarted = True
        else:
            self.tracker.load(state["tracker"])
        self.env.load_state(state["env"])
        # metrics.jsonl keeps exactly the iterations this checkpoint has seen.
        log = self.out / "metrics.jsonl"
        if log.exists() and self.rank == 0:
            kept = [rec for rec in read_metrics(log) if rec["iteration"] <= self.iteration]
            write_text_atomic(log, "".join(json.dumps(rec) + "\n" for rec in kept))
