"""A nut that leaves its thread's helix while engaged: the pass-through fault.

A nut on a thread advances one pitch per turn, up when unscrewed and down when screwed on, so
while it is engaged its height and its turns keep `dz = s * pitch * dturns` (s = +1 for a
right-hand thread, whose unscrewing turns are counter-clockwise seen from above). A nut whose
height departs from that line by a full pitch or more has jumped a thread flank: it passed
through the bolt's thread, which a real nut cannot. The helix model holds the line exactly (to
float rounding); on Newton's SDF mesh contact it is a measured fault (docs/reproduction.md).

Departures are measured within each stretch of engaged frames, from the stretch's first frame,
so a nut that is released, falls and catches the thread again starts a new stretch.
"""

from __future__ import annotations

import numpy as np

TOLERANCE_PITCHES = 1.0
"""A departure of this many pitches or more is a fault: the thread's own clearance and the
contact's compliance move a nut on a mesh thread by a fraction of a pitch, never a whole one."""


def helix_departure(height: np.ndarray, turns: np.ndarray, engaged: np.ndarray, pitch: float, right_hand: bool = True) -> np.ndarray:
    """Per trial, the largest |height change - s * pitch * turns change| [m] over its engaged
    frames, each measured from the first frame of its engaged stretch; 0 for a trial never
    engaged. `height`, `turns` [K, F] per frame, `engaged` [K, F] bool."""
    height, turns, engaged = np.asarray(height, np.float64), np.asarray(turns, np.float64), np.asarray(engaged, bool)
    sign = 1.0 if right_hand else -1.0
    off = height - sign * pitch * turns
    # Each frame's stretch starts where the engaged flag last rose: index of that frame.
    frames = np.arange(height.shape[1])[None, :]
    rise = engaged & ~np.concatenate([np.zeros_like(engaged[:, :1]), engaged[:, :-1]], axis=1)
    start = np.maximum.accumulate(np.where(rise, frames, 0), axis=1)
    reference = np.take_along_axis(off, start, axis=1)
    return np.where(engaged, np.abs(off - reference), 0.0).max(axis=1)


def pass_through_faults(departure: np.ndarray, pitch: float) -> np.ndarray:
    """Which trials' nuts left the helix by TOLERANCE_PITCHES or more (bool per trial)."""
    return np.asarray(departure) >= TOLERANCE_PITCHES * pitch
