"""Data-parallel training over processes with torch.distributed (NCCL on GPUs, gloo on CPUs).

Launch with `torchrun --nproc-per-node G -m warp_nutbolt train ...` (or `warp-nutbolt train
--gpus G`). Each rank simulates its own worlds on its own device; what must agree is reduced
across ranks: gradients (averaged before clipping), the observation normaliser's batch moments,
the advantage normalisation, the epoch KL behind the adaptive learning rate, and the logged
totals. With equal batches per rank, one update equals a single process's on the combined batch.
"""

from __future__ import annotations

import atexit
import os

import torch


class Reducer:
    """A single process: every reduction is the identity."""

    rank, world_size = 0, 1

    def sum_(self, t: torch.Tensor) -> torch.Tensor:
        return t

    def mean_(self, t: torch.Tensor) -> torch.Tensor:
        return t

    def broadcast_(self, t: torch.Tensor) -> torch.Tensor:
        return t


class DistReducer(Reducer):
    def __init__(self):
        import torch.distributed as dist

        self.dist = dist
        self.rank, self.world_size = dist.get_rank(), dist.get_world_size()

    def sum_(self, t: torch.Tensor) -> torch.Tensor:
        self.dist.all_reduce(t, op=self.dist.ReduceOp.SUM)
        return t

    def mean_(self, t: torch.Tensor) -> torch.Tensor:
        self.sum_(t)
        t /= self.world_size
        return t

    def broadcast_(self, t: torch.Tensor) -> torch.Tensor:
        self.dist.broadcast(t, src=0)
        return t


def from_environment(device: str) -> tuple[Reducer, str]:
    """The reducer for this process and its device (cuda:LOCAL_RANK under torchrun with CUDA)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return Reducer(), device
    import torch.distributed as dist

    local = int(os.environ.get("LOCAL_RANK", "0"))
    if device.startswith("cuda"):
        device = f"cuda:{local}"
        torch.cuda.set_device(local)
    if not dist.is_initialized():
        dist.init_process_group(backend="nccl" if device.startswith("cuda") else "gloo")
        atexit.register(destroy_process_group)
    return DistReducer(), device


def destroy_process_group() -> None:
    """End the process group while the interpreter is still whole. Left to interpreter
    finalisation, gloo's worker threads can outlive Python and abort the rank with "terminate
    called without an active exception" (SIGABRT) after its work is done (pytorch/pytorch#190489)."""
    import torch.distributed as dist

    if dist.is_initialized():
        dist.destroy_process_group()
