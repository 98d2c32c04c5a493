"""Where a policy came from: whether any ancestor learned from the scripted expert's actions or
started episodes from its states, and how much training it took in all.

Every checkpoint and policy file carries a top-level `lineage`, `eval` copies it into eval.json
and `table` shows it. It carries through `train --init-from` (the parent's lineage is folded in)
and `train --resume` (restored with the run). A result "from scratch" is one whose lineage has
`expert_actions` false.

    expert_actions   true if any ancestor fitted the expert's actions (--dagger, --pretrain-expert)
                     or was anchored to a policy that had
    expert_states    true if any ancestor's episodes started from the expert's states (the
                     curriculum's "expert" source)
    transitions      every training transition, ancestors included (imitation rounds counted)
    train_seconds    wall time of training, ancestors included; null where a run did not record it
    devices          the devices the runs trained on, e.g. ["cpu"] or ["cuda:0", "cpu"]
    seed             this run's training seed
"""

from __future__ import annotations

from pathlib import Path

LINEAGE_FIELDS = ("expert_actions", "expert_states", "transitions", "train_seconds", "devices", "seed")


def run_lineage(config: dict, parent: dict | None = None) -> dict:
    """The lineage a run starts with, from its config (`TrainConfig.to_dict()`) and its
    `--init-from` parent's lineage; `transitions` and `train_seconds` are the parent's so far
    (the run adds its own: `with_progress`)."""
    curriculum = (config.get("env_overrides") or {}).get("curriculum") or {}
    fits_expert = bool(config.get("dagger_rounds") or config.get("pretrain_expert_episodes"))
    from_expert_states = bool(curriculum.get("stages")) and curriculum.get("source") == "expert"
    parent = parent or {}
    devices = list(parent.get("devices") or [])
    device = config.get("device")
    if device and device not in devices:
        devices.insert(0, device)
    seconds = parent.get("train_seconds", 0.0) if parent else 0.0
    return {
        "expert_actions": fits_expert or bool(parent.get("expert_actions")),
        "expert_states": from_expert_states or bool(parent.get("expert_states")),
        "transitions": int(parent.get("transitions") or 0),
        "train_seconds": seconds,
        "devices": devices,
        "seed": config.get("seed"),
    }


def with_progress(start: dict, transitions: int, seconds: float) -> dict:
    """`start` (run_lineage) after this run's own `transitions` and `seconds` of training."""
    spent = None if start["train_seconds"] is None else round(start["train_seconds"] + seconds, 3)
    return start | {"transitions": start["transitions"] + int(transitions), "train_seconds": spent}


def lineage_of(state: dict, depth: int = 0) -> dict:
    """A checkpoint's or policy file's lineage. For one written before lineage existed, what its
    config says, following its --init-from parent where that file is still there (its path as
    the run was given it); `null` fields where that is not enough."""
    if isinstance(state.get("lineage"), dict):
        return state["lineage"]
    config = state.get("config") or {}
    parent = None
    if config.get("init_from"):
        parent = _parent_lineage(Path(config["init_from"]), depth)
    derived = run_lineage(config, parent)
    if config.get("init_from") and parent is None:
        # The parent is gone: what it learned from and how long it trained are unknown.
        derived["expert_actions"] = True if derived["expert_actions"] else None
        derived["expert_states"] = True if derived["expert_states"] else None
        derived["transitions"] = None
    else:
        derived["transitions"] = derived["transitions"] + int(state.get("transitions") or 0) or None
    derived["train_seconds"] = None  # not recorded before lineage existed
    return derived


def _parent_lineage(path: Path, depth: int) -> dict | None:
    from warp_nutbolt.io.checkpoint import CheckpointError, load_checkpoint

    if depth >= 16 or not path.is_file():
        return None
    try:
        return lineage_of(load_checkpoint(path), depth + 1)
    except CheckpointError:
        return None
