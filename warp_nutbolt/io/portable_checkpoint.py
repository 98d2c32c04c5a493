"""Shrink a nut-task training checkpoint to what another machine needs to continue it.

A GPU run's latest.pt holds 4096 worlds' state (about 4.8 of its 6.1 MB), which a preemptible
job moving between machines, or a size-limited transfer, need not carry. The portable
copy keeps the learner, its optimiser, the random generators and the env's global arrays (the
curriculum stage); `train --resume` then continues the learner exactly, the worlds from new
episodes.

    python -m warp_nutbolt.io.portable_checkpoint RUN/checkpoints/latest.pt OUT.pt
"""

from __future__ import annotations

import argparse
from pathlib import Path

from warp_nutbolt.io.checkpoint import load_checkpoint, portable_resume_state, save_checkpoint
from warp_nutbolt.tasks.unscrew import GLOBAL_STATE_ARRAYS


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("out", type=Path)
    args = ap.parse_args()
    save_checkpoint(args.out, portable_resume_state(load_checkpoint(args.checkpoint), GLOBAL_STATE_ARRAYS), keep_previous=False)
    print(f"{args.out}: {args.out.stat().st_size / 2**20:.2f} MiB (from {args.checkpoint.stat().st_size / 2**20:.2f} MiB)")


if __name__ == "__main__":
    main()
