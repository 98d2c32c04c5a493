"""`warp-nutbolt eval` and `warp-nutbolt table`: run seeded trials, write Table I, plots and data."""

from __future__ import annotations

import json
from pathlib import Path

from warp_nutbolt.config.errors import ConfigError
from warp_nutbolt.evaluation.trials import PAPER_TABLE_I, POST, PRE, table_one
from warp_nutbolt.io.atomic_write import atomic_file, write_text_atomic
from warp_nutbolt.io.episode_file import read_episode
from warp_nutbolt.io.lineage import lineage_of
from warp_nutbolt.kernels.curriculum_count import BANK_START_KINDS, START_KIND_LABELS

LABELS = {"fingertip_nut_xy": "Fingertip midpoint-nut xy distance (m)", "fingertip_nut_z": "Fingertip midpoint-nut z distance (m)", "nut_target": "Nut-target distance (m)"}


def evaluate(
    checkpoint: Path | None, out: Path, trials: int = 10, seed: int = 0, device: str = "cpu", steps: int | None = None,
    episode_length: int | None = None, expert: bool = False, start_turns: float | None = None, thread: str | None = None,
    env_settings: dict | None = None, progress=None,
) -> dict:  # fmt: skip
    """Trial i is world i of one batch, started as an env seeded `seed + i`; deterministic actions
    of the checkpoint's policy, or of the scripted expert with `expert=True` (checkpoint None).
    From the paper's start state, or with `start_turns` from the expert's own states with at
    most that many turns to go (`recorder.evaluation_overrides`). `thread`: the thread model to
    play on instead of the checkpoint's (the expert's default: helix). `env_settings`: the
    expert's env overrides (`eval --set`; a checkpoint plays in its own). `progress(step, steps)`:
    called after every policy step of the trials' one batched episode."""
    from warp_nutbolt.evaluation.recorder import record_expert, record_policy

    out = Path(out)
    if expert:
        episode_path = record_expert(
            out / "episodes.npz", trials=trials, seed=seed, device=device, steps=steps, episode_length=episode_length, start_turns=start_turns,
            thread=thread or "helix", progress=progress, **(env_settings or {}),
        )
    else:
        from warp_nutbolt.io.checkpoint import load_checkpoint

        state = load_checkpoint(checkpoint)
        if state["config"].get("task") == "point-mass":
            if start_turns is not None or thread is not None:
                raise ConfigError("--start-turns and --thread need a nut-and-bolt checkpoint; the point-mass task has no thread")
            from warp_nutbolt.evaluation.point_mass import evaluate_point_mass

            return evaluate_point_mass(state, checkpoint, out, trials, seed, device, episode_length)
        episode_path = record_policy(
            checkpoint, out / "episodes.npz", trials=trials, seed=seed, device=device, steps=steps, episode_length=episode_length, state=state,
            start_turns=start_turns, thread=thread, progress=progress,
        )
    ep = read_episode(episode_path)
    length = ep.metadata["task_config"]["episode_length"]
    source = {"controller": "expert"} if expert else {"checkpoint": str(checkpoint)}
    start = "paper" if start_turns is None else {"expert_states_max_turns_to_go": float(start_turns)}
    result = {
        **source, "variant": ep.metadata["variant"], "seed": seed, "start": start, "episode_length": length,
        "time_limit_s": length * ep.metadata["policy_dt"], "thread": ep.metadata["sim_config"]["thread"], **table_one(ep),
    }  # fmt: skip
    # Where the policy came from (warp_nutbolt/io/lineage.py); the scripted expert has none.
    result["lineage"] = None if expert else lineage_of(state)
    if env_settings:
        result["env_settings"] = env_settings
    if start_turns is not None:
        result["by_start_state"] = outcomes_by_start_state(result["per_trial"])
    name = "expert" if expert else result["variant"]
    write_text_atomic(out / "eval.json", json.dumps(result, indent=2) + "\n")
    write_text_atomic(out / "table.md", markdown_table([result], [out.name]))
    write_per_step_csv(ep, out / "per_step.csv")
    plot_distances(ep, out / "distances.png", title=f"{name}: {trials} trials")
    return result


START_STATES = tuple(START_KIND_LABELS[kind] for kind in BANK_START_KINDS)


def outcomes_by_start_state(per_trial: list[dict]) -> dict:
    """Trials and successes by where a trial from the expert's states began (after its first
    step): the nut already off the thread, on it in both fingers' grip, or on it and not gripped
    (the expert was regripping)."""
    out = {kind: {"trials": 0, "successes": 0} for kind in START_STATES}
    for t in per_trial:
        kind = "off_thread" if not t["on_thread_first_step"] else "held" if t["grasped_first_step"] else "not_held"
        out[START_KIND_LABELS[kind]]["trials"] += 1
        out[START_KIND_LABELS[kind]]["successes"] += int(t["success"])
    return out


def _cell(stats: dict | None, key: str) -> str:
    return "-" if stats is None else f"{stats[key]:.4f}"


def markdown_table(results: list[dict], names: list[str], with_paper: bool = True) -> str:
    """Table I layout: one column group (Mean, Max, Min) per evaluation, the paper's beside the
    first evaluation of each variant (several evaluations of one variant share it)."""
    cols, shown = [], set()
    for res, name in zip(results, names):
        start = res.get("start", "paper")  # older eval.json files all started at the paper's start
        from_paper_start = start == "paper"
        label = "" if from_paper_start else f", from expert states <= {start['expert_states_max_turns_to_go']:g} turns to go"
        cols.append((f"{name} ({res['variant']}{label})", res))
        # The paper's column only beside a result from the paper's own start state.
        paper = PAPER_TABLE_I.get(res["variant"]) if with_paper and from_paper_start and res["variant"] not in shown else None
        if paper:
            shown.add(res["variant"])
            cols.append((f"paper {res['variant']}", {"paper": paper}))
    head = "| | " + " | ".join(f"{c} mean | max | min" for c, _ in cols) + " |"
    rule = "|---|" + "---:|---:|---:|" * len(cols)
    lines = [head, rule]

    def overall(label, fn):
        lines.append(f"| {label} | " + " | ".join(f"{fn(r)} | | " for _, r in cols) + " |")

    def rate(r):
        if "paper" in r:
            return f"{100 * r['paper']['success_rate']:.0f}%"
        lo, hi = r["success_rate_wilson95"]
        return f"{100 * r['success_rate']:.0f}% ({r['successes']}/{r['trials']}; 95% CI {100 * lo:.0f}-{100 * hi:.0f}%)"

    def sep(r):
        v = r["paper"]["separation_time_s"] if "paper" in r else r["separation_time_s"]
        return "-" if v is None else f"{v:.2f}"

    overall("Task success rate", rate)
    overall("Separation time (s)", sep)
    for phase, keys, paper_key in (("Pre-separation", PRE, "pre"), ("Post-separation", POST, "post")):
        lines.append(f"| *{phase}* |" + " | | |" * len(cols))
        for key in keys:
            cells = []
            for _, r in cols:
                if "paper" in r:
                    cells += [f"{x:.4f}" for x in r["paper"][paper_key][key]]
                else:
                    s = r["pre_separation" if paper_key == "pre" else "post_separation"][key]
                    cells += [_cell(s, "mean"), _cell(s, "max"), _cell(s, "min")]
            lines.append(f"| {LABELS[key]} | " + " | ".join(cells) + " |")
    # Beyond Table I (not in the paper; older eval.json files lack it).
    lines.append("| *Beyond Table I* |" + " | | |" * len(cols))
    cells = []
    for _, r in cols:
        s = None if "paper" in r else r.get("nut_rise_m")
        cells += [_cell(s, "mean"), _cell(s, "max"), _cell(s, "min")]
    lines.append("| Nut rise, first to last frame (m) | " + " | ".join(cells) + " |")
    faults = ["-" if "paper" in r or r.get("pass_through_faults") is None else f"{r['pass_through_faults']} of {r['trials']}" for _, r in cols]
    lines.append("| Nuts through the thread (pass-through faults) | " + " | ".join(f"{c} | | " for c in faults) + " |")
    lines.append("| *Lineage* |" + " | | |" * len(cols))
    for label, key in (("Expert actions in training", "expert_actions"), ("Starts from expert states", "expert_states"), ("Training transitions", "transitions")):
        lines.append(f"| {label} | " + " | ".join(f"{_lineage_cell(r, key)} | | " for _, r in cols) + " |")
    return "\n".join(lines) + "\n"


def _lineage_cell(result: dict, key: str) -> str:
    """One lineage field of an evaluation as the table shows it ('-': the paper, the expert, or
    an eval.json written before lineage existed; '?': not recorded for that policy)."""
    lineage = None if "paper" in result else result.get("lineage")
    if lineage is None:
        return "-"
    value = lineage.get(key)
    if value is None:
        return "?"
    if isinstance(value, bool):
        return "yes" if value else "no"
    return f"{value:,}"


def write_per_step_csv(ep, path: Path) -> None:
    names = ep.metadata["distance_names"]
    rows = ["trial,frame,time_s," + ",".join(names)]
    for k in range(ep.trials):
        for f in range(ep.frames):
            rows.append(f"{k},{f},{ep['time'][f]:.4f}," + ",".join(f"{x:.6g}" for x in ep["distances"][k, f]))
    write_text_atomic(path, "\n".join(rows) + "\n")


def plot_distances(ep, path: Path, title: str) -> None:
    """Fig. 4 style: each distance over time, mean across trials with the min-max band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = ep.metadata["distance_names"][:3]
    t = ep["time"]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6), constrained_layout=True)
    for ax, i, name in zip(axes, range(3), names):
        d = ep["distances"][:, :, i]
        ax.fill_between(t, d.min(axis=0), d.max(axis=0), alpha=0.25, label="min-max")
        ax.plot(t, d.mean(axis=0), label="mean")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(LABELS[name])
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.suptitle(title)
    with atomic_file(path, "wb") as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)


def distinct_names(dirs: list[Path]) -> list[str]:
    """Column names for `dirs`: each one's last path parts, as many as tell it from the others
    (runs/a/eval and runs/b/eval become a/eval and b/eval)."""
    parts = [Path(d).resolve().parts for d in dirs]
    depth = [1] * len(dirs)
    while True:
        names = [str(Path(*p[-k:])) for p, k in zip(parts, depth)]
        clash = {n for n in names if names.count(n) > 1}
        grow = [i for i, n in enumerate(names) if n in clash and depth[i] < len(parts[i])]
        if not grow:
            return names
        for i in grow:
            depth[i] += 1


def table(dirs: list[Path], out: Path) -> str:
    results = []
    for d in dirs:
        f = Path(d) / "eval.json"
        if not f.is_file():
            raise FileNotFoundError(f"{f}: no eval.json there (run `warp-nutbolt eval --out {d}` first)")
        results.append(json.loads(f.read_text()))
    names = distinct_names([Path(d) for d in dirs])
    text = markdown_table(results, names)
    write_text_atomic(Path(out), text)
    return text
