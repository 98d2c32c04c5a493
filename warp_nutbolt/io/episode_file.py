"""Episode files: what the viewer, the USD export and the trajectory tools read.

Format `warp_nutbolt.episode`, version 1: one NumPy `.npz` archive (written atomically), holding

    metadata_json  uint8 [bytes]   UTF-8 JSON, see `Episode.metadata` below
    time           float64 [F+1]    seconds since the start; frame 0 is the start state
    body_q         float32 [K, F+1, B, 7]  every body of the trial's world: position [m] in the
                                    robot base frame + xyzw quaternion
    joint_q        float32 [K, F+1, 8]     arm joints 1-6 [rad], both finger openings [m]
    targets        float32 [K, F+1, 7]     the 20 Hz command: arm joints [rad], finger opening [m]
    nut_turns      float64 [K, F+1]        turns of the nut since the start (unwrapped yaw)
    on_thread      int8 [K, F+1]           1 while the thread model holds the nut on the thread
                                    (recorded episodes since 2026-12-17; optional)
    distances      float32 [K, F+1, 4]     Table I quantities per frame: fingertip-midpoint-nut
                                    xy and z [m], nut-target [m], separated (1/0)
    actions        float32 [K, F, 7]       policy actions in [-1, 1] (policy episodes only)
    reward_terms   float32 [K, F, 8]       eq. (1)-(9) terms per step (policy and expert episodes)
    metrics        float32 [K, F, M]       the env's per-step metrics, named by `metric_names`
                                    (policy and expert episodes; Table I quantities, phase flags)

K trials (one world each), F policy steps. The metadata names everything needed to rebuild the
scene: `sim_config` and `task_config` (the full dataclasses as dicts), `seed`, `policy_dt`,
`body_labels`, `distance_names`, `term_names`, `target` (point C), `separation_height`,
`controller` ('policy', 'expert' or 'scripted') and, for policies, `checkpoint`.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from warp_nutbolt.io.atomic_write import atomic_file

FORMAT = "warp_nutbolt.episode"
VERSION = 1
REQUIRED = ("time", "body_q", "joint_q", "targets", "nut_turns", "distances")
OPTIONAL = ("actions", "reward_terms", "metrics")
DISTANCE_NAMES = ("fingertip_nut_xy", "fingertip_nut_z", "nut_target", "separated")


class EpisodeFileError(ValueError):
    """An episode file is missing, damaged, or of a version this code does not read."""


@dataclass
class Episode:
    metadata: dict
    arrays: dict

    @property
    def trials(self) -> int:
        return self.arrays["body_q"].shape[0]

    @property
    def frames(self) -> int:
        return self.arrays["body_q"].shape[1]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]


def write_episode(path: Path, metadata: dict, arrays: dict) -> Path:
    """Validate shapes and write atomically (a temporary file renamed into place)."""
    path = Path(path)
    missing = [k for k in REQUIRED if k not in arrays]
    if missing:
        raise EpisodeFileError(f"cannot write {path}: arrays {missing} are missing")
    k, f1 = arrays["body_q"].shape[:2]
    for name in REQUIRED:
        if arrays[name].shape[: 1 if name == "time" else 2] != ((f1,) if name == "time" else (k, f1)):
            raise EpisodeFileError(f"cannot write {path}: {name} has shape {arrays[name].shape}, expected ({k}, {f1}, ...)")
    meta = {"format": FORMAT, "version": VERSION, **metadata}
    payload = {name: np.asarray(a) for name, a in arrays.items()}
    payload["metadata_json"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with atomic_file(path, "wb") as f:
        np.savez_compressed(f, **payload)
    return path


def read_episode(path: Path) -> Episode:
    path = Path(path)
    if not path.is_file():
        raise EpisodeFileError(f"{path}: no such episode file (record one with `warp-nutbolt record`)")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as err:
        if isinstance(err, ValueError) and ("pickle" in str(err) or "Object arrays" in str(err)):
            # numpy's text advises loading it unsafely: never pass that on.
            raise EpisodeFileError(
                f"{path} holds pickled Python objects, which could run code when loaded, so it is refused; "
                "use an episode file written by `warp-nutbolt record`"
            ) from None
        raise EpisodeFileError(f"{path} is damaged or not an episode file ({err}); record it again") from None
    raw = arrays.pop("metadata_json", None)
    if raw is None:
        raise EpisodeFileError(f"{path} has no metadata: not a warp_nutbolt episode file")
    try:
        meta = json.loads(raw.tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise EpisodeFileError(f"{path}: its metadata is damaged ({err}); record it again") from None
    if meta.get("format") != FORMAT:
        raise EpisodeFileError(f"{path} is a {meta.get('format')!r} file, not a {FORMAT!r} file")
    if meta.get("version") != VERSION:
        raise EpisodeFileError(
            f"{path} is episode format version {meta.get('version')!r}; this warp_nutbolt reads version {VERSION} only"
        )
    missing = [k for k in REQUIRED if k not in arrays]
    if missing:
        raise EpisodeFileError(f"{path} is damaged: arrays {missing} are missing")
    return Episode(metadata=meta, arrays=arrays)
