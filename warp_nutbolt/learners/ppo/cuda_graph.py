"""One PPO minibatch step (forward, backward, gradient clip, Adam) replayed as a CUDA graph.

At 4096 worlds the update is launch-bound: about 200 kernels per minibatch step, each a few
microseconds of GPU work behind tens of microseconds of Python and launch overhead (measured in
docs/performance.md). A graph replays them all with one launch. The math is the eager step's:
the same function is captured, reading its minibatch through a static index buffer.
"""

from __future__ import annotations

from collections.abc import Callable

import torch


class GraphedStep:
    """Calls `step(idx) -> stats` eagerly for the first `warmup` calls (on a side stream, as
    torch's capture recipe asks, so the allocator and cuBLAS settle), then captures it once per
    minibatch size and replays it. `stats` is overwritten by the next replay: consume it first
    (any later kernel on the current stream is ordered after the replay)."""

    def __init__(self, step: Callable[[torch.Tensor], torch.Tensor], warmup: int = 3):
        self.step, self.warmup = step, warmup
        self.calls = 0
        self.side: torch.cuda.Stream | None = None
        self.graphs: dict[int, tuple[torch.cuda.CUDAGraph, torch.Tensor, torch.Tensor]] = {}

    def __call__(self, idx: torch.Tensor) -> torch.Tensor:
        self.calls += 1
        if self.calls <= self.warmup:
            side = self.side = self.side or torch.cuda.Stream(idx.device)
            side.wait_stream(torch.cuda.current_stream(idx.device))
            with torch.cuda.stream(side):
                stats = self.step(idx)
            torch.cuda.current_stream(idx.device).wait_stream(side)
            return stats
        entry = self.graphs.get(idx.numel())
        if entry is None:
            static_idx = idx.clone()
            graph = torch.cuda.CUDAGraph()
            with torch.cuda.graph(graph):  # records only: nothing runs until replay
                static_stats = self.step(static_idx)
            entry = self.graphs[idx.numel()] = (graph, static_idx, static_stats)
        graph, static_idx, static_stats = entry
        static_idx.copy_(idx)
        graph.replay()
        return static_stats
