"""The GPU experiment plan, resumable across device calls.

Each step is one `warp-nutbolt` (or benchmark) command. Every step that ran is listed in
WORK/done.json with its exit status, and a second call with the same --work skips those that
exited 0, so it continues where the first stopped (and runs a failed step again); a training cut
off by the deadline continues with `train --resume` (a checkpoint per iteration: a step still
running STOP_GRACE_S before the budget ends is sent SIGINT, so `train` writes its checkpoint).
At the end of every call the results so far are packed into OUT (episode files and TensorBoard
events stay behind: they are large and can be regenerated from the checkpoints).

Usage: python benchmarks/gpu_experiment.py --work /tmp/exp --out $OUT --budget 550 [--only STEP...]
(`--smoke` runs the plan itself on the CPU at 4 worlds, 1 iteration and 2 trials.)

The copied checkout is not pip-installed there: link the packages that pyproject.toml maps into
warp_nutbolt (`ln -sfn $PWD/kernels warp_nutbolt/kernels`, the same for assets and viewer) and put
/tmp/site and the checkout on PYTHONPATH (../shared/gpu/README.md). That machine has no
tensorboardX: training then writes metrics.jsonl alone.

Each call: `source benchmarks/gpu_call_setup.sh`, this script, `source benchmarks/gpu_call_save.sh`
(the run and done.json come back in $OUT/resume.tar; carried back as .gpu-carry/resume.tar, the
setup restores them onto a fresh machine, so a training continues with --resume wherever it runs).

The machine has no network and a call carries at most 64 MiB with the tree, so the wheels and
the sm_90 kernel cache (benchmarks/cuda_kernel_cache.py, so that the steps skip most first-use
compiles) travel in parts: benchmarks/gpu_slim_tree.py sets the results this plan does not read
aside, benchmarks/gpu_restage.py cuts .gpu-carry/s1 .. sN, each call carries one part, and the
last one runs this script. docs/gpu_sessions.md gives those calls step by step, the steps the
next call should run, and what each device session ran.
"""

from __future__ import annotations

import argparse
import json
import shutil
import signal
import subprocess
import sys
import tarfile
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from warp_nutbolt.atomic_write import write_text_atomic
from warp_nutbolt.checkpoint import CheckpointError, load_checkpoint, policy_state, portable_resume_state, save_checkpoint
from warp_nutbolt.env import GLOBAL_STATE_ARRAYS
from warp_nutbolt.ppo.trainer import snapshot_path
from warp_nutbolt.task_config import VARIANTS as VARIANT_SETTINGS
from warp_nutbolt.training import DAGGER_STATE

VARIANTS = ("rt-ir", "rt-i", "rt-r", "ppo", "peb")
# The paper's reward pays r_IM anywhere; gated on the boundary terms it cannot be farmed in the
# air (docs/results.md, CPU run). Every variant trains on the same gated reward.
REWARD = ["--set", "reward.im_near_nut_only=true"]
LIMITS = (500, 700, 900)  # 25, 35 and 45 s at 20 Hz
CLI = [sys.executable, "-m", "warp_nutbolt"]


@dataclass(frozen=True)
class Scale:
    device: str = "cuda"
    worlds: int = 4096
    iterations: int = 120  # 4096 worlds x 32 steps x 120 = 15.7M transitions per variant
    trials: int = 100


SMOKE = Scale(device="cpu", worlds=4, iterations=1, trials=2)


def train_cmd(scale: Scale, run: Path, variant: str, extra: list[str]) -> list[str]:
    if (run / "config.json").exists():
        return CLI + ["train", "--resume", str(run), "--no-progress"]
    shutil.rmtree(run, ignore_errors=True)  # cut off before its config was written
    return CLI + ["train", "--variant", variant, "--device", scale.device, "--worlds", str(scale.worlds), "--iterations", str(scale.iterations), "--seed", "0", "--out", str(run), "--no-progress", *REWARD, *extra]


LEARNABLE_ITERATIONS = (700, 1420)
"""Totals after the first and the second training call of the 2026-12-15 run (4096 worlds x 32
steps: 92M, 210M transitions)."""
LEARNABLE = [
    "--set", 'curriculum={"stages": [0, 0.25, 1, 3, 6], "source": "expert", "min_episodes": 256, "advance_success": 0.6, "expert_episodes": 64}',
    "--set", "ppo.init_log_std=-1.0",
]  # fmt: skip
"""The 2026-12-15 run (min_episodes 256 was above the ~190-240 episodes a 700-step iteration ends:
its curriculum could not advance whatever the success)."""

FINE_ITERATIONS = (150, 330, 510, 700, 900, 1100)
"""Totals asked of the 1/480 s run's training steps; each call stops at its budget and the next
one resumes (4096 worlds x 32 steps = 131k transitions per iteration, about 1.9 s each on an
H100: docs/results.md)."""
FINE = ["--preset", "learnable-gpu"]
"""2026-12-16 (ppo/config.py PRESETS): 1/480 s physics (24 steps per policy step), at which the
pads hold the nut under the first policy's exploration noise (at 1/120 s it slips out within
10-20 steps: benchmarks/grip_hold.py); the first policy's gripper closed on the nut (A_g = -0.5);
a curriculum that can advance."""


RESULTS = Path(__file__).resolve().parent.parent / "docs" / "results"
"""The committed results some steps start from or evaluate."""

WARM_ITERATIONS = (150, 430, 710, 990)
"""Totals asked of the warm-started run's calls: about 1.8 s per iteration at 4096 worlds, so that the
first call (565 s, of which start-up and the expert's bank took about 140 s on 2026-12-17) also has
time for both evaluations (about 32 s and a minute)."""
WARM_POLICY = RESULTS / "gpu-h100-2026-12-17/policies/rt-ir-fine-311.pt"
WARM = FINE + ["--init-from", str(WARM_POLICY), "--set", "curriculum.start_stage=1"]
"""The learnable-gpu preset from the committed iteration-311 weights, at stage 1 (docs/results.md)."""


DAGGER_ITERATIONS = (0, 100, 250, 400)
"""Totals of the DAgger-started runs' steps: 0 is the imitated policy alone (evaluated before PPO
moves it), then PPO from the paper's start (4096 worlds x 32 steps per iteration)."""
DAGGER = [
    "--set", "physics_dt=0.0020833333333333333", "--set", "substeps=24",
    "--dagger", "16", "--dagger-worlds", "64", "--set", "ppo.init_log_std=-3.9",
    "--set", "ppo.freeze_obs_norm=true", "--set", "ppo.learning_rate=1e-5",
]  # fmt: skip
"""2026-12-17 (fifth session): 16 DAgger rounds from the scripted expert (ppo/dagger.py; on the CPU
the actor's own episodes from the paper's start succeeded in 1-10 of 16 per round, docs/results.md),
at 1/480 s physics, ending as the best actor of its own rounds, then PPO with a narrow exploration
(sigma 0.02). Sixth session: the CPU policy lost every success under noise of 0.05 and of 0.01;
PPO from it at learning rate 5e-4 moved it by a KL of 28 in its first iteration, and the
observation normaliser's drift alone read as a KL of up to 0.28 an iteration, so PPO starts at 1e-5 with
the normaliser frozen."""
DAGGER_DART = DAGGER + ["--dagger-noise", "0.02", "--dagger", "9"]
"""The same with DART's noise of 0.02 on the executed actions (PPO's own exploration), the labels
clean, in 9 rounds as on the CPU, where its policy reached C in 100 of 100 held-out trials (a round
is one 700-step episode whatever the worlds; a run cut between rounds resumes them on the same
machine, training.DAGGER_STATE). (The smooth expert, `--dagger-expert smooth`, did worse on the CPU: its actor alone 3 and 0
of 16 in rounds 8 and 9, against 2 and 10 with the step expert; docs/results.md.)"""

DAGGER_DART_16 = DAGGER_DART + ["--dagger-worlds", "16"]
"""The CPU's DART run exactly, 16 worlds a round (the later flag wins). At 64 worlds on an H200
(2026-12-20) the actor alone reached 70% and 3% in rounds 8 and 9, against 100% and 62% on the CPU
(docs/results/gpu-h200-2026-12-20/)."""
DAGGER_DART_FIT = DAGGER_DART + ["--fit-steps", "8000"]
"""64 worlds a round, fitted with four times the steps: the CPU run's passes over its pooled labels
(each fit is a fixed count of 4,096-sample steps, so the 64-world pool got a quarter of them)."""
DAGGER_DART_FIT_SEED_1 = DAGGER_DART_FIT + ["--seed", "1"]
"""The same with training seed 1 (the later flag wins): on the CPU the 16-world recipe that gave
100 of 100 with seed 0 fell to rounds of 0 and 2 of 16 with seed 1 (docs/results/cpu-dagger-2026-12-20/)."""
DAGGER_DART_FIT_12_SEED_1 = DAGGER_DART_FIT_SEED_1 + ["--dagger", "12"]
"""Seed 1 again, with 12 rounds (five with the actor alone): on the CPU at 16 worlds this took seed 1
from 48 to 89 of 100 (docs/results/cpu-dagger-2026-12-20/dart-12-rounds-seed-1/)."""
DAGGER_DART_FIT_JL = DAGGER_DART_FIT + [
    "--set", "robot.velocity_limit=0.7", "--set", 'robot.command_profile="jerk-limited"',
    "--set", "robot.profile_acceleration=10", "--set", "robot.profile_jerk=200",
]  # fmt: skip
"""The 99% recipe trained through the arm's jerk-limited motion profile at the UR5e's own
acceleration and jerk (issue 18, item 5: the paper re-trained for the hardware): the exported
file is then the simulator's own command stream, and on the CPU such a policy repeated its
closed-loop outcome open loop in 20 of 20 trials (docs/results.md, ninth session)."""

ANCHORED_ITERATIONS = (100, 250, 400)
ANCHORED = [
    "--set", "physics_dt=0.0020833333333333333", "--set", "substeps=24", "--init-log-std", "-3.9",
    "--set", "ppo.freeze_obs_norm=true", "--set", "ppo.learning_rate=1e-5",
    "--set", "ppo.critic_warmup_iterations=20", "--set", "ppo.anchor_coef=1.0", "--stagger-episodes",
]  # fmt: skip
"""Seventh session: PPO from the DAgger run's imitated policy (`--init-from`, a run of its own,
so the imitation is shared), its critic fitted alone for the first 20 iterations (2.6M
transitions at 4096 worlds) and the actor held near the imitated one by KL(imitated || policy)
at weight 1 (ppo/anchor.py), its first episodes staggered (`--stagger-episodes`: without it all
worlds reset together, each iteration holds one phase of the task, and the CPU critic's explained
variance fell below 0 at every phase change). On the CPU, PPO without these walked the policy off
its successes (docs/results.md)."""


TABLE_I_WORLDS = 1024
TABLE_I_ITERATIONS = 100
"""Table I (issue 18, item 2): each variant's PPO from an imitated start, at equal budgets: the
same seed, worlds, iterations (1024 x 32 x 100 = 3.3M transitions, IsaacLab's NutThread budget)
and ANCHORED settings, the variant alone deciding the time input, the success reward's scaling
and the bootstrap at the limit."""

TABLE_I_EARLY_ITERATION = 50
"""Table I is also read at this iteration (half the budget, 1.6M transitions), from each run's
snapshot (`train --snapshot-every`): on the CPU the variants' order turned over between two
budgets (docs/results.md), so one budget alone does not rank them."""

TABLE_I_START_WITH_TIME = RESULTS / "cpu-dagger-2026-12-20/dart-12-rounds-seed-1/policies/rt-ir-dart-12-seed1-best.pt"
"""The start of the variants that observe the remaining time: the CPU's 12-round DART recipe for
rt-ir at training seed 1 (its evaluations: docs/results/cpu-dagger-2026-12-20/)."""
TABLE_I_START_WITHOUT_TIME = RESULTS / "cpu-dagger-2026-12-20/dart-12-rounds-ppo-variant/policies/ppo-dart-12-best.pt"
"""The start of the variants that do not: the same recipe for the ppo variant's observation at
training seed 0 (thirteenth session)."""


def table_i_start(variant: str) -> Path:
    """The imitated start of a Table I run. DAgger never reads the reward, so the imitation
    depends on the variant only through what the policy observes. Both starts come from one
    recipe (12 DART rounds of 16 worlds on the CPU) and succeed about as often (92 and 85 of 100
    held-out trials with sorted contacts, docs/results.md), with room above them for PPO to show a difference. The
    99% GPU actor (`train-dart-fit-rt-ir-0`, docs/results/gpu-h200-2026-12-20-dart-fit/) would
    leave the time-input variants at the ceiling, and its recipe for the other observation
    (`train-dart-fit-ppo-0`) costs about 690 s of device time."""
    return TABLE_I_START_WITH_TIME if VARIANT_SETTINGS[variant].time_input else TABLE_I_START_WITHOUT_TIME


def learnable_cmd(
    scale: Scale, run: Path, total: int, settings: list[str] = LEARNABLE, variant: str = "rt-ir", worlds: int | None = None, seed: int = 0
) -> list[str]:
    # A run cut during its DAgger rounds continues them (training.DAGGER_STATE) on the same
    # machine; the state is too large for resume.tar, so a fresh machine plays them again.
    if (run / "checkpoints" / "latest.pt").exists() or (run / DAGGER_STATE).exists():
        return CLI + ["train", "--resume", str(run), "--iterations", str(total), "--no-progress"]
    shutil.rmtree(run, ignore_errors=True)
    return CLI + ["train", "--variant", variant, "--device", scale.device, "--worlds", str(worlds or scale.worlds), "--iterations", str(total), "--seed", str(seed), "--out", str(run), "--no-progress", *settings]


STOP_GRACE_S = 45
"""Seconds before the call's end at which a step is asked to stop (SIGINT), for its last
iteration and checkpoint."""

EVAL_SEED = 100_000
"""Evaluation trials use seeds EVAL_SEED + i: training seeds its worlds 0 .. worlds - 1, so the two
never meet (the runs up to 2026-12-15 evaluated on seeds 0-99, inside the training worlds' range)."""


DAGGER_EVAL_SEED = 700_000
"""The DAgger-started policies' trials: seeds no run had touched when they were trained (a
prototype's diagnostics on 2026-12-17 had looked at 100,000-100,015)."""


CPU_DART_POLICY = RESULTS / "cpu-dagger-2026-12-18/dart-9-rounds/policies/rt-ir-dart-9-best.pt"
"""DAgger with DART noise 0.02, 9 rounds of 16 worlds on the CPU (2026-12-18): reached C in 100 of
100 held-out trials there."""


def eval_cmd(scale: Scale, run: Path, out: Path, limit: int | None = None, seed: int = EVAL_SEED, checkpoint: str = "latest.pt") -> list[str]:
    cmd = CLI + ["eval", "--checkpoint", str(run / "checkpoints" / checkpoint), "--trials", str(scale.trials), "--seed", str(seed), "--device", scale.device, "--out", str(out)]
    return cmd + (["--episode-length", str(limit)] if limit else [])


FINE, COARSE = ["--thread-mesh", "fine"], ["--thread-mesh", "coarse"]
EVERY = {k: ["--collide-every", str(k)] for k in (1, 2, 3)}
GAP_1MM = ["--contact-gap", "0.001"]
SDF_CANDIDATES = {
    "fine-reference": (FINE + EVERY[1], ["1024"]),
    "coarse": (COARSE + EVERY[1], None),
    "coarse-gap-1mm": (COARSE + GAP_1MM + EVERY[1], None),
    "coarse-every-2": (COARSE + EVERY[2], None),
    "coarse-gap-1mm-every-2": (COARSE + GAP_1MM + EVERY[2], None),
    "coarse-96-gap-1mm": (COARSE + ["--segments-per-turn", "96"] + GAP_1MM + EVERY[1], None),
    "coarse-gap-1mm-256": (COARSE + GAP_1MM + ["--sdf-max-resolution", "256"] + EVERY[1], None),
    "coarse-gap-1mm-every-3": (COARSE + GAP_1MM + EVERY[3], None),
    "hydro-coarse-256": (COARSE + ["--contact-model", "hydroelastic", "--sdf-max-resolution", "256"] + EVERY[1], None),
    "hydro-coarse-128": (COARSE + ["--contact-model", "hydroelastic", "--sdf-max-resolution", "128"] + EVERY[1], None),
    "24-256": (FINE + ["--segments-per-turn", "24", "--sdf-max-resolution", "256"] + EVERY[1], None),
    "every-2": (FINE + EVERY[2], None),
    "gap-2mm": (FINE + ["--contact-gap", "0.002"] + EVERY[1], None),
    "24-256-every-2": (FINE + ["--segments-per-turn", "24", "--sdf-max-resolution", "256"] + EVERY[2], None),
    "defaults": ([], None),
}
"""Issue 19's sdf settings under test (`gpu_plan.py` flags, and world counts where not 256, 1024
and 4096), each spelt out in full since the sdf defaults became the winner's (coarse, every 2):
the fine scene as the reference for the grasp check and the rate (1024 worlds only: flat
from 256 up, docs/performance.md);
the coarse thread meshes (the profile's corners only, 11x fewer triangles), with a 1 mm contact
gap, the narrow phase on every k-th substep, 96 segments per turn or a 256 grid; Newton's
hydroelastic contact on the coarse meshes' SDFs at 256 and 128 (its own example's); then the grid
mesh at 24 segments per turn with a 256 grid (3.5x at 1024 worlds on an H200, 2026-12-21), k = 2
and a 2 mm gap on the fine mesh. All ran on an H100 on 2026-12-22 (docs/performance.md). Then the
sdf defaults as they are now (coarse-every-2 since that run), once more: how repeatable its rise
per turn is."""

CANDIDATE_FLAG_SETTINGS = {
    "--thread-mesh": "sdf.thread_mesh", "--contact-gap": "sdf.contact_gap", "--collide-every": "collide_every",
    "--segments-per-turn": "nut_bolt.segments_per_turn", "--sdf-max-resolution": "sdf.max_resolution", "--contact-model": "sdf.contact_model",
}  # fmt: skip
"""Each `gpu_plan.py` candidate flag as the `warp-nutbolt bench --set` key it stands for."""


def candidate_settings(flags: list[str]) -> list[str]:
    """A candidate's `gpu_plan.py` flags as `bench --set KEY=VALUE` arguments (VALUE in JSON)."""
    out = []
    for flag, value in zip(flags[::2], flags[1::2]):
        try:
            json.loads(value)
        except json.JSONDecodeError:
            value = json.dumps(value)  # a word, such as coarse, is a JSON string
        out += ["--set", f"{CANDIDATE_FLAG_SETTINGS[flag]}={value}"]
    return out


SDF_TRIANGLE_PAIRS = 131072
SDF_COPY = (
    "from pathlib import Path; from warp_nutbolt.checkpoint import load_checkpoint, save_checkpoint; "
    "s = load_checkpoint(Path('{source}')); "
    "s['config'].setdefault('env_overrides', {{}})['sdf'] = {sdf!r}; "
    "save_checkpoint(Path('{out}'), s, keep_previous=False)"
)


def plan(work: Path, scale: Scale) -> list[tuple[str, object]]:
    runs, evals, dev = work / "runs", work / "eval", scale.device
    steps: list[tuple[str, object]] = [
        # The torque sweep already ran without overflow (docs/results/gpu-h100-2026-12-12/).
        ("sdf", [sys.executable, "benchmarks/gpu_plan.py", "--out", str(work / "sdf"), "--threads", "sdf", "--worlds", "256", "1024", "4096", "--skip-sweep", "--train-worlds", "0", "--steps", "20", "--device", dev]),
    ]
    for v in VARIANTS:
        steps.append((f"train-{v}", lambda v=v: train_cmd(scale, runs / v, v, [])))
        steps.append((f"eval-{v}", eval_cmd(scale, runs / v, evals / v)))
    steps.append(("train-range", lambda: train_cmd(scale, runs / "rt-ir-range", "rt-ir", ["--episode-length-range", str(LIMITS[0]), str(LIMITS[-1])])))
    for limit in LIMITS:
        steps.append((f"eval-range-{limit}", eval_cmd(scale, runs / "rt-ir-range", evals / f"rt-ir-range-{limit}", limit)))
        if limit != 700:
            steps.append((f"eval-fixed-{limit}", eval_cmd(scale, runs / "rt-ir", evals / f"rt-ir-{limit}", limit)))
    # Making the task learnable (2026-12-15): the expert over 100 trials, then rt-ir on the
    # progress reward with the expert-state curriculum (PPO from scratch), carried
    # over two calls with --resume, evaluated after each from the paper's start.
    steps.append(("eval-expert", CLI + ["eval", "--expert", "--trials", str(scale.trials), "--seed", "0", "--device", dev, "--out", str(evals / "expert")]))
    learn = runs / "rt-ir-learnable"
    for k, total in enumerate(LEARNABLE_ITERATIONS if scale is not SMOKE else (1, 2)):
        steps.append((f"train-learnable-{k + 1}", lambda total=total: learnable_cmd(scale, learn, total)))
        steps.append((f"eval-learnable-{k + 1}", eval_cmd(scale, learn, evals / f"rt-ir-learnable-{k + 1}")))
    # 2026-12-16: the same at 1/480 s physics with the gripper starting closed (FINE), three calls.
    fine = runs / "rt-ir-fine"
    for k, total in enumerate(FINE_ITERATIONS if scale is not SMOKE else (1, 2, 3)):
        steps.append((f"train-fine-{k + 1}", lambda total=total: learnable_cmd(scale, fine, total, FINE)))
        steps.append((f"eval-fine-{k + 1}", eval_cmd(scale, fine, evals / f"rt-ir-fine-{k + 1}")))
    # 2026-12-17: the same preset afresh, now that the curriculum judges a stage only on the
    # episodes that started at it (kernels/curriculum_count.py; the 2026-12-17 run advanced on
    # episodes of the stage before) and draws half of a stage's starts from its new states. After each call: the paper's start, and the expert's states
    # within one turn of separation (where along the task it fails).
    judged = runs / "rt-ir-judged"
    for k, total in enumerate(FINE_ITERATIONS if scale is not SMOKE else (1, 2, 3)):
        steps.append((f"train-judged-{k + 1}", lambda total=total: learnable_cmd(scale, judged, total, FINE)))
        steps.append((f"eval-judged-{k + 1}", eval_cmd(scale, judged, evals / f"rt-ir-judged-{k + 1}")))
        steps.append((f"diag-judged-{k + 1}", eval_cmd(scale, judged, evals / f"rt-ir-judged-{k + 1}-start-1") + ["--start-turns", "1"]))
    # 2026-12-17 (fourth session): the same curriculum, but its learner starts from the committed
    # 2026-12-17 policy (311 iterations, 40.8M transitions, which carries a free nut to C) at stage 1,
    # so that the call's minutes go on the on-thread starts rather than on stage 0 again.
    warm = runs / "rt-ir-warm"
    for k, total in enumerate(WARM_ITERATIONS if scale is not SMOKE else (1, 2, 3)):
        steps.append((f"train-warm-{k + 1}", lambda total=total: learnable_cmd(scale, warm, total, WARM)))
        steps.append((f"eval-warm-{k + 1}", eval_cmd(scale, warm, evals / f"rt-ir-warm-{k + 1}")))
        steps.append((f"diag-warm-{k + 1}", eval_cmd(scale, warm, evals / f"rt-ir-warm-{k + 1}-start-1") + ["--start-turns", "1"]))
    # 2026-12-19: the CPU's DART policy (100 of 100 on the CPU's helix) on the GPU, on the same
    # thread model and seeds (do the two devices agree?) and on the sdf thread (issue 18, item 4).
    # On the sdf thread 100 worlds overflowed Newton's contact reduction at its default 16,384
    # triangle pairs per world (docs/results/gpu-h200-2026-12-19/): the sdf evaluation runs a copy
    # of the policy whose config asks for SDF_TRIANGLE_PAIRS.
    sdf_policy = work / "cpu-dart-sdf.pt"
    sdf_settings = {"triangle_pairs_per_world": SDF_TRIANGLE_PAIRS}
    steps.append(("sdf-policy-copy", [sys.executable, "-c", SDF_COPY.format(source=CPU_DART_POLICY, out=sdf_policy, sdf=sdf_settings)]))
    steps.append(("eval-cpu-dart-helix", CLI + ["eval", "--checkpoint", str(CPU_DART_POLICY), "--trials", str(scale.trials), "--seed", str(DAGGER_EVAL_SEED), "--device", dev, "--thread", "helix", "--out", str(evals / "cpu-dart-helix")]))
    # On the sdf thread 100 trials ran past three calls (95, 481 and 367 s; an evaluation starts
    # over when cut), so they run as four quarters, each a step of its own.
    quarter = max(1, scale.trials // 4)

    def sdf_quarters(policy: Path, name: str) -> list[tuple[str, list[str]]]:
        return [
            (f"eval-{name}-{seed}", CLI + ["eval", "--checkpoint", str(policy), "--trials", str(quarter), "--seed", str(seed), "--device", dev, "--thread", "sdf", "--out", str(evals / f"{name}-{seed}")])
            for seed in range(DAGGER_EVAL_SEED, DAGGER_EVAL_SEED + 4 * quarter, quarter)
        ]

    steps += sdf_quarters(sdf_policy, "cpu-dart-sdf")
    # 2026-12-17 (fifth session): DAgger from the expert, then PPO from the paper's start; rt-ir
    # first (issue 18, item 1), then the other four variants at the same settings and totals.
    for v in ("rt-ir", *(x for x in VARIANTS if x != "rt-ir")):
        run = runs / f"{v}-dagger"
        for k, total in enumerate(DAGGER_ITERATIONS if scale is not SMOKE else (0, 1)):
            steps.append((f"train-dagger-{v}-{k}", lambda v=v, run=run, total=total: learnable_cmd(scale, run, total, DAGGER, v)))
            steps.append((f"eval-dagger-{v}-{k}", eval_cmd(scale, run, evals / f"{v}-dagger-{k}", seed=DAGGER_EVAL_SEED)))
        for name, settings in (("dart", DAGGER_DART), ("dart16", DAGGER_DART_16), ("dart-fit", DAGGER_DART_FIT), ("dart-fit-seed-1", DAGGER_DART_FIT_SEED_1), ("dart-fit-12-seed-1", DAGGER_DART_FIT_12_SEED_1), ("dart-fit-jl", DAGGER_DART_FIT_JL)):
            run = runs / f"{v}-{name}"
            for k, total in enumerate(DAGGER_ITERATIONS if scale is not SMOKE else (0, 1)):
                steps.append((f"train-{name}-{v}-{k}", lambda v=v, run=run, total=total, settings=settings: learnable_cmd(scale, run, total, settings, v)))
                steps.append((f"eval-{name}-{v}-{k}", eval_cmd(scale, run, evals / f"{v}-{name}-{k}", seed=DAGGER_EVAL_SEED)))
                if k == 0:  # the imitation alone at the limits it never trained at (issue 18, item 3)
                    for limit in (LIMITS[0], LIMITS[-1]):
                        steps.append((f"eval-{name}-{v}-{k}-{limit}", eval_cmd(scale, run, evals / f"{v}-{name}-{k}-{limit}", limit, DAGGER_EVAL_SEED)))
        # PPO from each imitation's policy, a run of its own (ANCHORED): -anchored from DAgger, -dart-anchored from DART.
        for source, name in ((runs / f"{v}-dagger", "anchored"), (runs / f"{v}-dart", "dart-anchored")):
            anchored = runs / f"{v}-{name}"
            for k, total in enumerate(ANCHORED_ITERATIONS if scale is not SMOKE else (1, 2)):
                start = ["--init-from", str(source / "checkpoints" / "latest.pt")]
                steps.append((f"train-{name}-{v}-{k + 1}", lambda v=v, run=anchored, total=total, start=start: learnable_cmd(scale, run, total, ANCHORED + start, v)))
                steps.append((f"eval-{name}-{v}-{k + 1}", eval_cmd(scale, anchored, evals / f"{v}-{name}-{k + 1}", seed=DAGGER_EVAL_SEED)))
    # Table I at equal budgets (twelfth session): every variant's PPO from its imitated start,
    # then the fixed-limit rt-ir and one trained on limits drawn from 25-45 s at the three limits.
    table_worlds = TABLE_I_WORLDS if scale is not SMOKE else scale.worlds
    table_iterations = TABLE_I_ITERATIONS if scale is not SMOKE else 2
    early = TABLE_I_EARLY_ITERATION if scale is not SMOKE else 1
    table_runs = {v: (v, []) for v in VARIANTS} | {"rt-ir-range": ("rt-ir", ["--episode-length-range", str(LIMITS[0]), str(LIMITS[-1])])}
    for name, (v, extra) in table_runs.items():
        run = runs / f"table1-{name}"
        start = ["--init-from", str(table_i_start(v)), "--snapshot-every", str(early)]
        steps.append((f"train-table1-{name}", lambda v=v, run=run, start=start, extra=extra: learnable_cmd(scale, run, table_iterations, ANCHORED + start + extra, v, table_worlds)))
        steps.append((f"eval-table1-{name}", eval_cmd(scale, run, evals / f"table1-{name}", seed=DAGGER_EVAL_SEED)))
        snapshot = snapshot_path(run, early).name
        steps.append((f"eval-table1-{name}-it{early}", eval_cmd(scale, run, evals / f"table1-{name}-it{early}", seed=DAGGER_EVAL_SEED, checkpoint=snapshot)))
    for name in ("rt-ir", "rt-ir-range"):
        for limit in (LIMITS[0], LIMITS[-1]):
            steps.append((f"eval-table1-{name}-{limit}", eval_cmd(scale, runs / f"table1-{name}", evals / f"table1-{name}-{limit}", limit, DAGGER_EVAL_SEED)))
    steps.append(("table1", CLI + ["table", *(str(evals / f"table1-{v}") for v in VARIANTS), "--out", str(work / "table1")]))
    steps.append((f"table1-it{early}", CLI + ["table", *(str(evals / f"table1-{v}-it{early}") for v in VARIANTS), "--out", str(work / f"table1-it{early}")]))
    # Twenty-fifth session: at seed 0 peb led rt-ir, rt-i and ppo trial by trial, not past a
    # Holm correction (docs/results.md). A second PPO seed from the same starts, the pairs in
    # question first (peb, ppo, rt-ir), at 3.3M only (no snapshot).
    for v in ("peb", "ppo", "rt-ir", "rt-i", "rt-r"):
        run = runs / f"table1-{v}-seed-1"
        start = ["--init-from", str(table_i_start(v))]
        steps.append((f"train-table1-{v}-seed-1", lambda v=v, run=run, start=start: learnable_cmd(scale, run, table_iterations, ANCHORED + start, v, table_worlds, seed=1)))
        steps.append((f"eval-table1-{v}-seed-1", eval_cmd(scale, run, evals / f"table1-{v}-seed-1", seed=DAGGER_EVAL_SEED)))
    steps.append(("table1-seed-1", CLI + ["table", *(str(evals / f"table1-{v}-seed-1") for v in VARIANTS), "--out", str(work / "table1-seed-1")]))
    # The sdf transfer failed, 2 of 100, with the pads holding the nut in 1.7% of steps
    # (docs/results/gpu-h100-2026-12-21-table1/): does the scripted expert, which closes the grip
    # deliberately, hold the sdf nut? At the DART policy's physics and at the default, and with
    # the helix scene's nut for the fingers (below).
    fine_physics = ["--set", f"physics_dt={1 / 480!r}", "--set", "substeps=24"]
    prism_grip = ["--set", 'sdf.grip_shape="prism"']
    for name, settings in (("fine", fine_physics), ("default", []), ("prism", prism_grip + fine_physics)):
        steps.append((f"eval-expert-sdf-{name}", CLI + [
            "eval", "--expert", "--thread", "sdf", "--trials", str(quarter), "--seed", str(DAGGER_EVAL_SEED), "--device", dev,
            "--set", f"sdf.triangle_pairs_per_world={SDF_TRIANGLE_PAIRS}", *settings, "--out", str(evals / f"expert-sdf-{name}"),
        ]))  # fmt: skip
    # The policy on the sdf thread with the helix scene's nut for the fingers (sdf.grip_shape
    # "prism"): what is left of the gap when the two thread models differ in the thread alone.
    prism_policy = work / "cpu-dart-sdf-prism.pt"
    prism_settings = sdf_settings | {"grip_shape": "prism"}
    steps.append(("sdf-prism-policy-copy", [sys.executable, "-c", SDF_COPY.format(source=CPU_DART_POLICY, out=prism_policy, sdf=prism_settings)]))
    steps += sdf_quarters(prism_policy, "cpu-dart-sdf-prism")
    # Issue 19: the rate against the contact gap and the narrow phase every k-th substep (the
    # mesh and grid axes ran on 2026-12-21), then each candidate setting measured for fidelity with
    # the helix cross-check's torque sweep and timed at 256-4096 worlds.
    steps.append(("sdf-cost-axes", [
        sys.executable, "benchmarks/sdf_cost.py", "--out", str(work / "sdf_cost_axes"), "--worlds", "1024", "--device", dev,
        "--skip-profile", "--axes", "contact_gaps", "collide_every",
    ]))  # fmt: skip
    for name, (flags, worlds) in SDF_CANDIDATES.items():
        steps.append((f"sdf-fidelity-{name}", [
            sys.executable, "benchmarks/gpu_plan.py", "--out", str(work / f"sdf-{name}"), "--threads", "sdf", "--worlds", *(worlds or ["256", "1024", "4096"]),
            "--train-worlds", "0", "--steps", "20", *flags, "--device", dev,
        ]))  # fmt: skip
    # Issue 19's "must show", as the command itself: `warp-nutbolt bench` at 4096 worlds with
    # each candidate's settings (`--set`), check_capacity passing, for the one the fidelity table
    # (benchmarks/sdf_fidelity_table.py) names; for "defaults", the command as it is typed.
    for name, (flags, _) in SDF_CANDIDATES.items():
        steps.append((f"sdf-bench-cli-{name}", [
            *CLI, "bench", "--device", dev, "--worlds", "4096", "--thread", "sdf", "--steps", "20", *candidate_settings(flags),
            "--out", str(work / "sdf-bench-cli" / f"{name}.json"),
        ]))  # fmt: skip
    # The per-kernel profile of one policy step on the defaults that the fidelity table chose, and
    # the helix-trained DART policy on them (2 of 100 on the fine mesh,
    # docs/results/gpu-h100-2026-12-21-table1/).
    steps.append(("sdf-cost-profile-defaults", [sys.executable, "benchmarks/sdf_cost.py", "--out", str(work / "sdf_cost_defaults"), "--worlds", "4096", "--device", dev, "--axes"]))
    # (The restored work folder has no copy of the policy: the copy step is its own here.)
    defaults_policy = work / "cpu-dart-sdf-defaults.pt"
    steps.append(("sdf-defaults-policy-copy", [sys.executable, "-c", SDF_COPY.format(source=CPU_DART_POLICY, out=defaults_policy, sdf=sdf_settings)]))
    steps += sdf_quarters(defaults_policy, "cpu-dart-sdf-defaults")
    # Fourteenth session: contacts are sorted on the helix thread; what that costs in the Table I
    # runs' setting (1024 worlds, 1/480 s physics), and that the sort replays in a CUDA graph.
    steps.append(("sorted-contacts-cost", [
        sys.executable, "benchmarks/sorted_contacts_cost.py", "--device", dev, "--worlds", str(table_worlds), "--steps", "20",
        "--repeats", "2", "--substeps", "24", "--physics-dt", str(1 / 480), "--out", str(work / "sorted_contacts" / "cost.json"),
    ]))  # fmt: skip
    steps.append(("cuda-graph-test", [sys.executable, "tests/test_cuda_graph_update.py"]))
    steps.append(("update-synthetic", [sys.executable, "benchmarks/update_profile.py", "--out", str(work / "update_profile"), "--synthetic", "--worlds", str(scale.worlds), "--device", dev]))
    for mode in ("off", "on"):
        steps.append((f"update-profile-{mode}", [sys.executable, "benchmarks/update_profile.py", "--out", str(work / "update_profile"), "--worlds", str(scale.worlds), "--warm-iterations", "8", "--cuda-graph", mode, "--device", dev]))
    steps.append(("sysid", CLI + ["sysid", "--synthetic", "--particles", "256", "--iterations", "80", "--device", dev, "--out", str(work / "sysid")]))
    # Issue 21: the designed excitation (the default design, seed 0), then the 256-particle swarm
    # and Levenberg-Marquardt on synthetic logs of it, all 11 parameters (docs/sysid.md).
    excitation = work / "excitation" / "excitation.csv"
    steps.append(("excitation", CLI + ["excitation", "--out", str(excitation), "--device", dev]))
    steps.append(("sysid-excitation", CLI + ["sysid", "--synthetic", "--excitation", str(excitation), "--particles", "256", "--iterations", "30", "--lm-iterations", "15", "--device", dev, "--out", str(work / "sysid-excitation")]))
    return steps


RESUME_FILES = ("config.json", "metrics.jsonl", "dagger.json")


def _add_checkpoint(tar: tarfile.TarFile, path: Path, arcname: str, state: dict) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / "latest.pt"
        save_checkpoint(copy, state, keep_previous=False)
        tar.add(copy, arcname=arcname)


def pack(work: Path, out: Path) -> None:
    """Small results in one archive, the per-step CSVs in a second, every run's policy (weights
    alone: checkpoint.policy_state) in a third, and in resume.tar what a fresh machine needs to
    resume the runs: done.json, the runs' logs and their checkpoints without the worlds' state
    (checkpoint.portable_resume_state). A file comes back only under 16 MiB, and four full
    4096-world checkpoints (5.3 MB each, most of it the worlds) are more."""
    out.mkdir(parents=True, exist_ok=True)
    with tarfile.open(out / "results.tar.gz", "w:gz") as tar:
        for p in sorted(work.rglob("*")):
            if p.is_file() and p.suffix not in (".npz", ".pt", ".csv") and "tb" not in p.relative_to(work).parts:
                tar.add(p, arcname=str(p.relative_to(work)))
    with tarfile.open(out / "per_step.tar.gz", "w:gz") as tar:
        for p in sorted(work.rglob("per_step.csv")):
            tar.add(p, arcname=str(p.relative_to(work)))
    states, snapshots = {}, {}
    for pattern, into in (("latest.pt", states), ("iteration-*.pt", snapshots)):
        for p in sorted(work.glob(f"runs/*/checkpoints/{pattern}")):
            try:
                into[p] = load_checkpoint(p)
            except CheckpointError as err:  # one unreadable run must not keep the others' results from coming back
                print(f"pack: {err}; left out", flush=True)
    with tarfile.open(out / "checkpoints.tar", "w") as tar:
        for p, state in (states | snapshots).items():
            _add_checkpoint(tar, p, str(p.relative_to(work)), policy_state(state))
    with tarfile.open(out / "resume.tar", "w") as tar:
        if (work / "done.json").is_file():
            tar.add(work / "done.json", arcname="done.json")
        for p in sorted(q for name in RESUME_FILES for q in work.glob(f"runs/*/{name}")):
            tar.add(p, arcname=str(p.relative_to(work)))
        for p, state in states.items():
            _add_checkpoint(tar, p, str(p.relative_to(work)), portable_resume_state(state, GLOBAL_STATE_ARRAYS))
        for p, state in snapshots.items():  # evaluated later, perhaps on a fresh machine: the policy suffices
            _add_checkpoint(tar, p, str(p.relative_to(work)), policy_state(state))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--budget", type=float, required=True, help="seconds this call may spend")
    ap.add_argument("--smoke", action="store_true", help="CPU, 4 worlds, 1 iteration, 2 trials: checks the plan itself")
    ap.add_argument("--only", nargs="+", default=None, metavar="STEP", help="run just these steps, in this order (names as in the summary, e.g. train-ppo eval-ppo sysid sdf)")
    ap.add_argument("--reserve", type=float, default=0.0, help="seconds a training step leaves for the steps after it (its evaluations): it is stopped that much earlier, and they still run")
    args = ap.parse_args()
    deadline = time.monotonic() + args.budget
    work = args.work
    (work / "logs").mkdir(parents=True, exist_ok=True)
    done_path = work / "done.json"
    done = json.loads(done_path.read_text()) if done_path.exists() else {}
    steps = plan(work, SMOKE if args.smoke else Scale())
    unknown = sorted(set(args.only or ()) - {name for name, _ in steps})
    if unknown:
        ap.error(f"unknown step(s) {', '.join(unknown)}; the plan has {', '.join(name for name, _ in steps)}")
    if args.only:  # in the order given: the most needed first, in case the budget runs out
        by_name = dict(steps)
        steps = [(name, by_name[name]) for name in args.only]
    for name, cmd in steps:
        if done.get(name, {}).get("rc") == 0:
            continue  # a failed step runs again: what made it fail may have been mended since
        left = deadline - time.monotonic()
        if left < 20:
            print(f"stopping before {name}: {left:.0f} s left", flush=True)
            break
        argv = cmd() if callable(cmd) else cmd
        print(f"[{time.strftime('%H:%M:%S')}] {name}: {' '.join(argv)}", flush=True)
        start = time.monotonic()
        with open(work / "logs" / f"{name}.log", "a") as log:
            proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT)
            reserve = args.reserve if name.startswith("train-") else 0.0
            try:
                rc = proc.wait(timeout=max(1.0, left - STOP_GRACE_S - reserve))
            except subprocess.TimeoutExpired:
                # Ctrl-C: `train` finishes its iteration, writes its checkpoint and exits 130, so the
                # next call resumes from here rather than from the last periodic checkpoint.
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(timeout=STOP_GRACE_S - 5)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
                print(f"  stopped after {time.monotonic() - start:.0f} s; the next call continues it", flush=True)
                if not reserve:
                    break
                continue  # the evaluations of what it has learned so far still run; it is not done
        wall = time.monotonic() - start
        done[name] = {"rc": rc, "wall_s": round(wall, 1)}
        write_text_atomic(done_path, json.dumps(done, indent=1))  # a call cut mid-write keeps the last whole list
        print(f"  rc {rc} in {wall:.0f} s", flush=True)
    pack(work, args.out)
    print("\nstep               rc   wall s")
    for name, r in done.items():
        print(f"{name:18s} {r['rc']:3d} {r['wall_s']:8.1f}")


if __name__ == "__main__":
    main()
