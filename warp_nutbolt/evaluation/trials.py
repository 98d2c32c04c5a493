"""Table I of the paper, computed from an episode file.

Per trial: success (the nut was within `success_z` in z and `success_xy` in xy of target C at
some frame), separation time (the first frame at which the nut was within the separation band
of C, times the frame time), and the mean of each distance over the trial's pre-separation
frames and over its post-separation frames. Table I's Mean / Max / Min are then taken across
trials of those per-trial means (the paper does not say; this reading keeps every trial's weight
equal, however long it took to separate). Post-separation statistics use the trials that
separated. We add the success rate's 95% Wilson interval.

The success tolerances are the run's own (`task_config.reward.success_z` / `success_xy` in the
episode's metadata, as the env that recorded it used them); episodes without a task config (the
scripted demo) are judged by `RewardParams`' defaults. Beyond Table I, each trial reports its
phase metrics: the fraction of steps with the fingertips in r_BB2's box and with both fingers
pressing on the nut, net nut turns, whether it separated, was lifted into r_TL's band, succeeded,
and whether its nut passed through the thread (evaluation/pass_through.py), counted as `pass_through_faults`.
"""

from __future__ import annotations

import math

import numpy as np

from warp_nutbolt.evaluation.pass_through import helix_departure, pass_through_faults
from warp_nutbolt.io.episode_file import Episode

PRE = ("fingertip_nut_xy", "fingertip_nut_z")
POST = ("nut_target", "fingertip_nut_xy", "fingertip_nut_z")

# The paper's Table I, for side-by-side tables: variant -> values.
PAPER_TABLE_I = {
    "rt-ir": {"success_rate": 0.9, "separation_time_s": 21.67, "pre": {"fingertip_nut_xy": (0.0044, 0.0121, 0.0001), "fingertip_nut_z": (0.0024, 0.0056, 0.00004)}, "post": {"nut_target": (0.0178, 0.0194, 0.0160), "fingertip_nut_xy": (0.0051, 0.0054, 0.0050), "fingertip_nut_z": (0.0060, 0.0062, 0.0058)}},
    "rt-r": {"success_rate": 0.7, "separation_time_s": 18.67, "pre": {"fingertip_nut_xy": (0.0059, 0.0101, 0.0001), "fingertip_nut_z": (0.0039, 0.0092, 0.00004)}, "post": {"nut_target": (0.0291, 0.0332, 0.0148), "fingertip_nut_xy": (0.0126, 0.0168, 0.0055), "fingertip_nut_z": (0.0149, 0.0181, 0.0068)}},
    "ppo": {"success_rate": 0.6, "separation_time_s": 18.80, "pre": {"fingertip_nut_xy": (0.0055, 0.0112, 0.0001), "fingertip_nut_z": (0.0046, 0.0114, 0.00004)}, "post": {"nut_target": (0.0383, 0.0405, 0.0270), "fingertip_nut_xy": (0.0185, 0.0216, 0.0125), "fingertip_nut_z": (0.0193, 0.0222, 0.0111)}},
    "peb": {"success_rate": 0.5, "separation_time_s": 23.45, "pre": {"fingertip_nut_xy": (0.0074, 0.0283, 0.0001), "fingertip_nut_z": (0.0037, 0.0070, 0.00004)}, "post": {"nut_target": (0.0400, 0.0468, 0.0240), "fingertip_nut_xy": (0.0139, 0.0177, 0.0082), "fingertip_nut_z": (0.0204, 0.0269, 0.010)}},
    "rt-i": {"success_rate": 0.6, "separation_time_s": 20.69, "pre": {"fingertip_nut_xy": (0.0063, 0.0171, 0.0001), "fingertip_nut_z": (0.0037, 0.0070, 0.00004)}, "post": {"nut_target": (0.0271, 0.0366, 0.0157), "fingertip_nut_xy": (0.0101, 0.0151, 0.0052), "fingertip_nut_z": (0.0178, 0.0269, 0.0020)}},
}


PHASE_FRACTIONS = {"in_box": "fraction_in_box", "grasped": "fraction_grasped", "lifted": "lifted"}


def _phase_columns(ep: Episode) -> dict[str, np.ndarray]:
    """Per-step phase flags [K, F] of an episode recorded with the env's metrics; 'lifted' as a
    per-step flag becomes 'was it ever lifted' through its max below."""
    if "metrics" not in ep.arrays or "metric_names" not in ep.metadata:
        return {}
    m = ep["metrics"].astype(np.float64)
    names = ep.metadata["metric_names"]
    out = {}
    for name, label in PHASE_FRACTIONS.items():
        if name in names:
            col = m[..., names.index(name)]
            out[label] = col if name != "lifted" else np.maximum.accumulate(col, axis=1)[:, -1:]
    return out


def wilson_interval(successes: int, trials: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion."""
    if trials == 0:
        return (0.0, 1.0)
    p = successes / trials
    denom = 1 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def _stats(values: list[float]) -> dict | None:
    if not values:
        return None
    v = np.asarray(values)
    return {"mean": float(v.mean()), "max": float(v.max()), "min": float(v.min())}


def success_tolerances(metadata: dict) -> tuple[float, float]:
    """(success_z, success_xy) [m] of the run that recorded an episode: one place for them."""
    from warp_nutbolt.config.task import RewardParams

    reward = (metadata.get("task_config") or {}).get("reward") or {}
    default = RewardParams()
    return float(reward.get("success_z", default.success_z)), float(reward.get("success_xy", default.success_xy))


def _pass_through(ep: Episode, separated: np.ndarray, nut_height: np.ndarray):
    """Each trial's departure from its thread's helix and whether it is a pass-through fault
    (evaluation/pass_through.py), over the frames before separation on which the thread model holds the
    nut; (None, None) for an episode recorded without the nut's turns."""
    if "nut_turns" not in ep.arrays or not (ep.metadata.get("sim_config") or {}).get("nut_bolt"):
        return None, None
    nut_bolt = ep.metadata["sim_config"]["nut_bolt"]
    engaged = ~np.maximum.accumulate(separated, axis=1)
    if "on_thread" in ep.arrays:
        engaged &= ep["on_thread"] > 0
    departure = helix_departure(nut_height, ep["nut_turns"], engaged, nut_bolt["pitch"], nut_bolt.get("right_hand", True))
    return departure, pass_through_faults(departure, nut_bolt["pitch"])


def table_one(ep: Episode) -> dict:
    success_z, success_xy = success_tolerances(ep.metadata)
    names = ep.metadata["distance_names"]
    d = ep["distances"].astype(np.float64)  # [K, F+1, 4]
    col = {n: i for i, n in enumerate(names)}
    dt = ep.metadata["policy_dt"]
    nut = ep["body_q"][:, :, ep.metadata["nut_body"], :3].astype(np.float64)
    target = np.asarray(ep.metadata["target"])
    off = target - nut
    at_target = (np.abs(off[..., 2]) < success_z) & (np.hypot(off[..., 0], off[..., 1]) < success_xy)
    phase = _phase_columns(ep)
    # Where each trial started (after its first policy step): the paper's start or a curriculum state.
    names_m = ep.metadata.get("metric_names") or []
    recorded = "metrics" in ep.arrays and "turns_to_go" in names_m and "grasped" in names_m
    start_turns = ep["metrics"][:, 0, names_m.index("turns_to_go")] if recorded else None
    start_grasped = ep["metrics"][:, 0, names_m.index("grasped")] > 0.5 if recorded else None
    # On the thread after the first step: the thread model's own flag where recorded (a nut just
    # released may sag below the separation height, so its turns to go are no test of it).
    start_on_thread = None
    if recorded:
        start_on_thread = ep["on_thread"][:, 1] > 0 if "on_thread" in ep.arrays else start_turns > 0.0
    departure, faults = _pass_through(ep, d[:, :, col["separated"]] > 0.5, nut[..., 2])
    trials = []
    pre = {n: [] for n in PRE}
    post = {n: [] for n in POST}
    for k in range(ep.trials):
        sep = d[k, :, col["separated"]] > 0.5
        first = int(np.argmax(sep)) if sep.any() else None
        trials.append({
            "trial": k,
            "success": bool(at_target[k].any()),
            "separated": first is not None,
            "separation_time_s": first * dt if first is not None else None,
            # Beyond Table I: progress when nothing succeeds (2 mm of rise per turn of M16 x 2).
            "nut_rise_m": float(nut[k, -1, 2] - nut[k, 0, 2]),
            **({"nut_turns": float(ep["nut_turns"][k, -1])} if "nut_turns" in ep.arrays else {}),
            **({"helix_departure_m": float(departure[k]), "pass_through": bool(faults[k])} if departure is not None else {}),
            **({name: float(col[k].mean()) for name, col in phase.items()}),
            **({"turns_to_go_first_step": float(start_turns[k]), "grasped_first_step": bool(start_grasped[k]),
                "on_thread_first_step": bool(start_on_thread[k])} if recorded else {}),
        })  # fmt: skip
        before = ~sep
        if before.any():
            for n in PRE:
                pre[n].append(float(d[k, before, col[n]].mean()))
        if first is not None:
            for n in POST:
                post[n].append(float(d[k, sep, col[n]].mean()))
    successes = sum(t["success"] for t in trials)
    times = [t["separation_time_s"] for t in trials if t["separated"]]
    lo, hi = wilson_interval(successes, len(trials))
    return {
        "trials": len(trials),
        "successes": successes,
        "success_rate": successes / len(trials),
        "success_rate_wilson95": [lo, hi],
        "separation_time_s": float(np.mean(times)) if times else None,
        "separated_trials": len(times),
        "pre_separation": {n: _stats(v) for n, v in pre.items()},
        "post_separation": {n: _stats(v) for n, v in post.items()},
        "nut_rise_m": _stats([t["nut_rise_m"] for t in trials]),
        "nut_turns": _stats([t["nut_turns"] for t in trials if "nut_turns" in t]),
        "pass_through_faults": int(faults.sum()) if faults is not None else None,
        "phase": {name: float(np.mean([t[name] for t in trials])) for name in phase},
        "success_tolerance_m": {"z": success_z, "xy": success_xy},
        "per_trial": trials,
    }
