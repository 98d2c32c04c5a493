"""Checkpoint files: written atomically, read without running any code they carry.

A `.pt` file is a pickle, and an ordinary `torch.load` runs whatever a crafted one asks. Ours are
read with `weights_only=True`, which rebuilds only tensors and plain containers (dict, list,
tuple, str, int, float, bool, None), so everything a checkpoint holds is kept to those types:
the config as plain data, the env's state as tensors. A file that needs more is refused, not run.

Saving keeps the previous good file beside the new one (`latest.prev.pt` next to `latest.pt`):
a checkpoint damaged after it was written (a copy cut short, a full disk elsewhere) then costs
one save interval, not the run.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from warp_nutbolt.io.atomic_write import atomic_file


class CheckpointError(ValueError):
    """The file is not a checkpoint this version can read; the message names the file and a fix."""


REQUIRED_KEYS = ("config", "agent")


def previous_path(path: Path) -> Path:
    """Where the checkpoint `path` replaced is kept: latest.pt -> latest.prev.pt."""
    path = Path(path)
    return path.with_name(f"{path.stem}.prev{path.suffix}")


def save_checkpoint(path: Path, state: dict, keep_previous: bool = True) -> None:
    """Write `state` to `path` atomically; the file it replaces becomes previous_path(path)."""
    path = Path(path)
    with atomic_file(path, "wb") as f:
        torch.save(state, f)
        f.flush()
        os.fsync(f.fileno())
        # The old file moves aside only once the new one is complete on disk.
        if keep_previous and path.exists():
            os.replace(path, previous_path(path))


def load_checkpoint(path: Path) -> dict:
    """The checkpoint at `path` as a dict of tensors and plain data, or CheckpointError."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint; pass DIR/checkpoints/latest.pt (or best.pt) of a training run")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises UnpicklingError, RuntimeError, EOFError, ... by cause
        text = str(err)
        if "GLOBAL numpy" in text:  # our own format before checkpoints held tensors only
            raise CheckpointError(
                f"{path}: written by a warp-nutbolt before 2026-12-16 (it holds NumPy arrays, which a weights-only load "
                "refuses); resume or evaluate it with that version, or retrain"
            ) from None
        if "Unsupported global" in text:  # a pickled object, not damage
            raise CheckpointError(
                f"{path}: refused to load: it holds Python objects beyond tensors and plain data, which could run code "
                "(a foreign or unsafe file); use a checkpoint written by `warp-nutbolt train`"
            ) from None
        detail = text.split("WeightsUnpickler error:")[-1].strip()
        reason = detail.splitlines()[0] if detail else type(err).__name__
        raise CheckpointError(f"{path}: not a readable checkpoint (damaged or truncated: {reason}); use another checkpoint") from None
    if not isinstance(state, dict) or any(k not in state for k in REQUIRED_KEYS):
        raise CheckpointError(f"{path}: not a warp-nutbolt checkpoint (it has no config and agent); use one written by `warp-nutbolt train`")
    return state


def policy_observation_size(state: dict) -> int:
    """How many values the checkpoint's policy observes (its normaliser's length): a policy
    loads only into an env of the same observation layout."""
    return int(state["agent"]["norm.mean"].shape[0])


def load_resumable(path: Path) -> dict:
    """The checkpoint at `path`, or, if that one is missing or unreadable, the one it replaced
    (saying so on stderr); CheckpointError naming both when neither loads."""
    import sys

    path = Path(path)
    try:
        return load_checkpoint(path)
    except CheckpointError as err:
        previous = previous_path(path)
        if not previous.is_file():
            raise
        state = load_checkpoint(previous)
        print(f"warp-nutbolt: {err}; resuming from the previous checkpoint {previous} (iteration {state.get('iteration')})", file=sys.stderr)
        return state


def saved_arrays(arrays: dict) -> dict:
    """An env's live device arrays (its `state_arrays()`) as host tensors to save: copies, since
    on the CPU `wp.array.numpy()` is a view of the live buffer. `assign_saved_arrays` restores them."""
    return {k: torch.from_numpy(a.numpy().copy()) for k, a in arrays.items()}


def assign_saved_arrays(arrays: dict, saved: dict) -> None:
    """Copy a checkpoint's saved tensors into an env's live device arrays (its `state_arrays()`),
    name by name and in place, so a captured graph keeps its pointers."""
    for name, value in saved.items():
        arrays[name].assign(value.numpy())


POLICY_KEYS = ("config", "iteration", "transitions", "best", "agent", "lineage")


def policy_state(state: dict) -> dict:
    """The policy alone: its run's config and counters and the agent's weights and normalisers,
    what `eval`, `record` and `--init-from` read. Without the optimiser, the generators and the
    worlds' state it is a small file to commit or bring back, but `train --resume` cannot continue it."""
    return {k: state[k] for k in POLICY_KEYS if k in state}


def portable_resume_state(state: dict, keep_env: tuple[str, ...]) -> dict:
    """A training checkpoint without its per-world state: the learner, its optimiser, every random
    generator and the env arrays named in `keep_env` (the env's global ones, such as the
    curriculum stage: env.GLOBAL_STATE_ARRAYS), about a quarter of the size at 4096 worlds.
    `train --resume` continues the learner from it exactly, with the worlds started afresh
    (learners/ppo/trainer.py)."""
    out = {k: v for k, v in state.items() if k not in ("env", "tracker")}
    out["env"] = {k: v for k, v in state.get("env", {}).items() if k in keep_env}
    out["env_worlds_left_out"] = True
    return out
