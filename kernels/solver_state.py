"""Solver state that a masked reset must clear."""

from __future__ import annotations

import warp as wp


@wp.kernel
def clear_warmstart_kernel(reset: wp.array[wp.int32], qacc_warmstart: wp.array2d[float]):
    """The solver warm-starts from last step's accelerations; a faulted world's may be NaN."""
    w = wp.tid()
    if reset[w] != 0:
        for i in range(qacc_warmstart.shape[1]):
            qacc_warmstart[w, i] = 0.0
