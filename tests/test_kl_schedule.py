"""The KL-adaptive learning rate follows SKRL's rule (threshold 0.008, factors 2 and 1.5)."""

import pytest

from warp_nutbolt.learners.ppo.kl_schedule import KLAdaptiveLR


def test_rate_moves_as_specified():
    s = KLAdaptiveLR(lr=1e-3)
    assert s.update(0.017) == pytest.approx(1e-3 / 1.5)  # KL > 2 x 0.008: divide
    assert s.update(0.016) == pytest.approx(1e-3 / 1.5)  # exactly 2 x 0.008: keep
    assert s.update(0.008) == pytest.approx(1e-3 / 1.5)  # in the band: keep
    assert s.update(0.0039) == pytest.approx(1e-3)  # KL < 0.008 / 2: multiply
    assert s.update(0.004) == pytest.approx(1e-3)  # exactly 0.008 / 2: keep


def test_rate_stays_within_bounds():
    s = KLAdaptiveLR(lr=9e-3)
    assert s.update(0.0) == 1e-2 and s.update(0.0) == 1e-2
    s = KLAdaptiveLR(lr=1.2e-6)
    assert s.update(1.0) == 1e-6 and s.update(1.0) == 1e-6
