"""The unscrewing task's start-state curriculum: the stage later episodes start at (at most so
many turns to separation, or the paper's start), the expert's states they are drawn from, and
the rule that moves it on. The env owns one and hands its device arrays to the reset and
bookkeeping kernels."""

from __future__ import annotations

import numpy as np
import torch
import warp as wp

from warp_nutbolt.config.errors import ConfigError
from warp_nutbolt.config.task import CurriculumParams
from warp_nutbolt.kernels.curriculum_count import ON_THREAD_KINDS, STAGE_LOG_SIZE, STAGE_SLOTS, START_KINDS

EMPTY_BANK = {
    "arm": np.zeros((1, 6), np.float32), "finger": np.zeros((1, 2), np.float32), "command": np.zeros((1, 7), np.float32),
    "theta": np.zeros(1, np.float32), "height": np.zeros(1, np.float32), "nut_pose": np.zeros((1, 7), np.float32),
    "step": np.zeros(1, np.int32),
}  # fmt: skip
"""A one-state bank of zeros for a curriculum that draws nothing from the expert: the reset
kernel's bank arrays must exist, and a bank count of 0 keeps it from reading them."""


class StartCurriculum:
    def __init__(self, params: CurriculumParams, bank: dict | None):
        """`bank`: the expert's states (experts/rollout.curriculum_start_bank), needed exactly
        when the curriculum's source is the expert. Call inside the env's device scope."""
        if params.draws_expert_states and bank is None:
            raise ConfigError(
                "an expert-state curriculum needs its start bank: build the env with make_env, or pass "
                "start_bank=warp_nutbolt.experts.rollout.curriculum_start_bank(sim_cfg, task_cfg)"
            )
        self.params, self.bank = params, bank
        self.turns = wp.array([params.stages[0] if params.stages else -1.0], dtype=float)
        """The current stage's most turns to go, float32 (1,); -1: the paper's start."""
        self.bank_count = wp.zeros(1, dtype=wp.int32)
        self.bank_band_first = wp.zeros(1, dtype=wp.int32)
        self.stage_log = wp.zeros(STAGE_LOG_SIZE, dtype=wp.int32)
        """Ended episodes and successes by start kind since the last `end_iteration`."""
        b = bank or EMPTY_BANK
        self.bank_arrays = {
            "bank_arm": wp.array(b["arm"], dtype=float), "bank_finger": wp.array(b["finger"], dtype=float),
            "bank_command": wp.array(b["command"], dtype=float), "bank_theta": wp.array(b["theta"], dtype=float),
            "bank_height": wp.array(b["height"], dtype=float), "bank_nut_pose": wp.array(b["nut_pose"], dtype=wp.transform),
            "bank_step": wp.array(b["step"], dtype=wp.int32),
        }  # fmt: skip
        self.stage = 0
        self.set_stage(params.start_stage)

    @property
    def stages(self) -> int:
        """Stages of the curriculum, the paper's start included (1 when it is off)."""
        return len(self.params.stages) + 1

    def fill_reset_spec(self, rs) -> None:
        """Give the reset kernel's ResetSpec the stage, the bank and how starts are drawn from it."""
        rs.min_turns_left = self.params.min_turns_left
        rs.turns_left_max = self.turns
        for name, array in self.bank_arrays.items():
            setattr(rs, name, array)
        rs.bank_count = self.bank_count
        rs.bank_band_first = self.bank_band_first
        rs.band_share = self.params.new_band_share
        rs.replay_share = self.params.final_replay_share
        rs.expert_time = int(self.params.expert_time)

    def set_stage(self, stage: int) -> None:
        """Start later episodes at `stage` (0 easiest; `stages - 1` is the paper's start)."""
        stages = self.params.stages
        if not 0 <= stage <= len(stages):
            raise ValueError(f"curriculum stage {stage} is out of range 0..{len(stages)}")
        self.stage = stage
        self.turns.assign(np.array([stages[stage] if stage < len(stages) else -1.0], dtype=np.float32))
        self._set_bank_count()

    def restore_stage(self) -> None:
        """After a checkpoint restored `turns`: the stage whose turns they are (the host copy and
        the bank follow)."""
        stages = np.array(list(self.params.stages) + [-1.0])
        self.set_stage(int(np.argmin(np.abs(stages - float(self.turns.numpy()[0])))))

    def widen_saved_log(self, saved: dict) -> dict:
        """A checkpoint's env arrays with its stage log padded to this log's size: checkpoints from
        before the paper's-start kind was counted hold three kinds (the log is kind-major, and
        zero between iterations)."""
        log = saved.get("stage_log")
        if log is None or log.numel() >= STAGE_LOG_SIZE:
            return saved
        return {**saved, "stage_log": torch.nn.functional.pad(log, (0, STAGE_LOG_SIZE - log.numel()))}

    def end_iteration(self, sum_over_ranks=None) -> dict:
        """Move on when the iteration's ended episodes that started at the current stage
        (kernels/curriculum_count.py; with `judge='on_thread'` past stage 0 only those that
        started with the nut on the thread) succeeded often enough. `sum_over_ranks` adds a tensor
        over the training ranks, so that every rank decides alike. The stage and its judged
        episodes go into the log."""
        if self.stages == 1:
            return {}
        counts = wp.to_torch(self.stage_log).to(torch.float64)
        if sum_over_ranks is not None:
            counts = sum_over_ranks(counts)
        by_kind = np.asarray(counts.tolist()).reshape(len(START_KINDS), len(STAGE_SLOTS))  # one host sync per iteration
        self.stage_log.zero_()
        cu, stage = self.params, self.stage
        judging = by_kind
        if cu.judge == "on_thread" and stage > 0:
            judging = by_kind[[START_KINDS.index(kind) for kind in ON_THREAD_KINDS]]
        judged, successes = (float(x) for x in judging.sum(axis=0))
        rate = successes / judged if judged else None
        if stage < self.stages - 1 and judged >= cu.min_episodes and rate >= cu.advance_success:
            self.set_stage(stage + 1)
        record = {"curriculum_stage": self.stage, "curriculum_episodes": int(judged), "curriculum_success_rate": rate}
        for kind, (episodes_k, successes_k) in zip(START_KINDS, by_kind):
            record[f"curriculum_start/{kind}/episodes"] = int(episodes_k)
            record[f"curriculum_start/{kind}/success_rate"] = float(successes_k / episodes_k) if episodes_k else None
        return record

    def _set_bank_count(self) -> None:
        """The bank states this stage draws from: those with at most the stage's turns to go, and
        among them its new band, those with more than the stage before's."""
        stages, bank, stage = self.params.stages, self.bank, self.stage
        count = first = 0
        if bank is not None and stage < len(stages):
            count = int(np.searchsorted(bank["turns_left"], stages[stage], side="right"))
            if stage > 0:
                first = int(np.searchsorted(bank["turns_left"], stages[stage - 1], side="right"))
        elif bank is not None and self.params.final_replay_share > 0.0:
            count = len(bank["turns_left"])  # the paper's start, replaying all of the bank
        self.bank_count.assign(np.array([count], dtype=np.int32))
        self.bank_band_first.assign(np.array([first], dtype=np.int32))
