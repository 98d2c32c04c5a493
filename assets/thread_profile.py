"""ISO 68-1 basic profile of a metric thread (60 degree flanks).

The basic profile over one pitch P, as a radius against the axial phase u in [0, 1):
crest flat of width P/8 at the major radius D/2 (centred on u = 0), a flank falling over 5P/16
to the root flat of width P/4 at the basic minor radius D1/2 = D/2 - 5H/8, and the flank back.
H = sqrt(3)/2 P is the height of the fundamental triangle.
"""

from __future__ import annotations

import math

import numpy as np

# Phase breakpoints of the basic profile, in pitches: crest flat, flank, root flat, flank.
CREST_END = 1.0 / 16.0
ROOT_START = 6.0 / 16.0
ROOT_END = 10.0 / 16.0
CREST_START = 15.0 / 16.0


def fundamental_height(pitch: float) -> float:
    """H = sqrt(3)/2 P [m]."""
    return 0.5 * math.sqrt(3.0) * pitch


def basic_minor_diameter(major_diameter: float, pitch: float) -> float:
    """D1 = D - 2 * 5H/8 = D - 1.0825 P [m]."""
    return major_diameter - 1.25 * fundamental_height(pitch)


def pitch_diameter(major_diameter: float, pitch: float) -> float:
    """D2 = D - 2 * 3H/8 = D - 0.6495 P [m]."""
    return major_diameter - 0.75 * fundamental_height(pitch)


def profile_radius(phase: np.ndarray, major_diameter: float, pitch: float) -> np.ndarray:
    """Radius of the basic profile [m] at axial phase `phase` (pitches, any real; wrapped to [0, 1))."""
    u = np.mod(phase, 1.0)
    r_major = 0.5 * major_diameter
    depth = 0.625 * fundamental_height(pitch)
    # 0 on the crest flat, 1 on the root flat, linear on the flanks.
    fall = np.clip((u - CREST_END) / (ROOT_START - CREST_END), 0.0, 1.0)
    rise = np.clip((CREST_START - u) / (CREST_START - ROOT_END), 0.0, 1.0)
    return r_major - depth * np.minimum(fall, rise)
