import math

import numpy as np

from warp_nutbolt.assets.thread_profile import basic_minor_diameter, pitch_diameter, profile_radius

D, P = 0.016, 0.002


def test_iso_diameters():
    # ISO 724 for M16 x 2: D1 = 13.835 mm, D2 = 14.701 mm.
    assert abs(basic_minor_diameter(D, P) - 0.013835) < 1e-6
    assert abs(pitch_diameter(D, P) - 0.014701) < 1e-6


def test_profile_crest_root_and_flank_angle():
    u = np.linspace(0, 1, 4001)
    r = profile_radius(u, D, P)
    assert abs(r.max() - D / 2) < 1e-12
    assert abs(r.min() - basic_minor_diameter(D, P) / 2) < 1e-12
    # Crest flat P/8, root flat P/4 (ISO 68-1).
    assert abs(np.mean(np.isclose(r, D / 2)) - 1 / 8) < 2e-3
    assert abs(np.mean(np.isclose(r, r.min())) - 1 / 4) < 2e-3
    # The flanks rise 60 deg to the axis... i.e. dr/dz = tan(60 deg) along the axis.
    slope = (profile_radius(0.2, D, P) - profile_radius(0.25, D, P)) / (0.05 * P)
    assert abs(slope - math.tan(math.radians(60))) < 1e-9
    # Periodic in the phase.
    assert np.allclose(profile_radius(u + 3, D, P), r)
