"""Our batched tasks as Gymnasium vector envs, for learners we did not write (skrl, rsl_rl, SB3).

`gymnasium.make_vec("WarpNutbolt/Unscrew-rt-ir-v0", num_envs=N, device="cpu")` builds N worlds
of the nut task (one id per time-limit variant and thread model; `PointMass-<variant>-v0` for
the toy task). Every world steps in one batched call, so this is a `VectorEnv` itself, not N
single envs under a vectoriser.

Semantics, as Gymnasium documents them for vector envs:

- Observations, rewards, terminated and truncated are torch tensors on the env's device
  (float32 [N, obs], float32 [N], bool [N], bool [N]); actions may be torch tensors or NumPy
  arrays of shape [N, action_dim] in [-1, 1]. The spaces are Boxes of float32.
- `terminated` and `truncated` stay apart: truncated is the time limit, terminated a true end
  (the nut task never terminates early: the paper ends episodes only at the limit).
- Autoreset mode SAME_STEP: a world whose episode ends is reset inside the same `step`; the
  returned observation is the new episode's first, and the last observation of the finished
  episode is in `infos["final_obs"]` ([N, obs], valid where `infos["_final_obs"]` is true).
  Bootstrapping a truncated episode must use that final observation, not the returned one.
- `reset(seed=s)` reseeds the worlds (world i as a task seeded s + i) by rebuilding the env;
  `reset()` without a seed starts a new episode in every world.
- `infos["metrics"]` holds the task's per-world metrics of the step (e.g. `success`).
"""

from __future__ import annotations

import gymnasium
import numpy as np
import torch
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from warp_nutbolt.config.task import VARIANTS


class WarpNutboltVectorEnv(VectorEnv):
    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self, num_envs: int = 4, device: str = "cpu", task: str = "nut", variant: str = "rt-ir", thread: str = "helix", seed: int = 0,
        verbose: bool = False, **overrides,
    ):  # fmt: skip
        """`verbose`: show Warp's info messages (banner, kernel module loads), hidden otherwise."""
        if task not in ("nut", "point-mass"):
            raise ValueError(f"task={task!r}: use 'nut' or 'point-mass'")
        from warp_nutbolt.sim.warp_messages import quiet_warp

        quiet_warp(verbose)
        self._spec = dict(num_envs=num_envs, device=device, task=task, variant=variant, thread=thread, verbose=verbose, overrides=overrides)
        self.env = self._build(seed)
        self.num_envs = num_envs
        self.device = self.env.torch_device
        self.single_observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (self.env.obs_dim,), np.float32)
        self.single_action_space = gymnasium.spaces.Box(-1.0, 1.0, (self.env.action_dim,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._seed = seed

    def _build(self, seed: int):
        s = self._spec
        if s["task"] == "point-mass":
            from warp_nutbolt.tasks.point_mass import PointMassEnv

            return PointMassEnv(device=s["device"], worlds=s["num_envs"], seed=seed, time_input=VARIANTS[s["variant"]].time_input, **s["overrides"])
        from warp_nutbolt.tasks.make_env import make_env

        return make_env(
            device=s["device"], worlds=s["num_envs"], variant=s["variant"], thread=s["thread"], seed=seed, verbose=s["verbose"], **s["overrides"]
        )

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)  # seeds self.np_random, as Gymnasium's own envs do
        if seed is not None and seed != self._seed:
            self.env, self._seed = self._build(seed), seed
        obs = self.env.reset()
        return obs.clone(), {}

    def step(self, actions):
        actions = torch.as_tensor(actions, dtype=torch.float32, device=self.device).reshape(self.num_envs, -1)
        obs, reward, terminated, truncated, extras = self.env.step(actions)
        done = terminated | truncated
        infos = {
            "final_obs": extras.final_obs.clone(),
            "_final_obs": done.clone(),
            "metrics": {k: v.clone() for k, v in extras.metrics.items()},
        }
        return obs.clone(), reward.clone(), terminated.clone(), truncated.clone(), infos
