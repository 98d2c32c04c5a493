"""Run a sequence of Warp launches once, then capture it and replay the graph: what the
simulator's step, the env's step and the sysid log replay each do.

The first call runs the launches eagerly, so that every module they use loads (and compiles)
outside a capture, where loading is not allowed on CUDA; it then records them into a graph
without running them again. Later calls replay the graph: one launch instead of many, on CUDA and
on the CPU alike. Nothing in the sequence may depend on a Python value that changes between calls.
"""

from __future__ import annotations

from collections.abc import Callable

import warp as wp


class CapturedStep:
    def __init__(self, launches: Callable[[], None], device, capture: bool = True):
        """`capture` False: every call runs `launches` eagerly (a debugging aid, and for devices
        without graphs)."""
        self.launches, self.device, self.capture = launches, device, capture
        self.graph = None

    def __call__(self) -> None:
        if self.graph is not None:
            wp.capture_launch(self.graph)
            return
        self.launches()
        if self.capture:
            with wp.ScopedCapture(device=self.device) as capture:
                self.launches()
            self.graph = capture.graph

    @property
    def captured(self) -> bool:
        """Whether calls replay a captured graph."""
        return self.graph is not None
