"""experiments/value_at_time_limit.py's returns and critic errors against a hand computation."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))

from value_at_time_limit import OUTCOMES, discounted_from, traces  # noqa: E402


def test_returns_to_and_past_the_limit_and_the_errors_against_them():
    """Two worlds, a limit of 3 steps and 2 steps past it, gamma 0.5: world 0 earns 1 per step
    and succeeded, world 1 earns 2 only past the limit and is still on the thread."""
    gamma, limit = 0.5, 3
    rewards = np.array([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 2.0], [1.0, 2.0]])
    np.testing.assert_allclose(discounted_from(rewards, gamma, 1, limit), [1.5, 0.0])
    np.testing.assert_allclose(discounted_from(rewards, gamma, 3, 5), [1.5, 3.0])
    values = np.array([[9.0, 9.0], [2.0, 1.0], [1.0, 2.0], [4.0, 5.0], [0.0, 0.0], [0.0, 0.0]])
    run = {"gamma": gamma, "limit": limit, "values": values, "rewards": rewards, "outcome": np.array([0, 2])}
    out = traces(run, window=1)
    assert set(out) == {OUTCOMES[0], OUTCOMES[2]}
    ok = out[OUTCOMES[0]]
    # Steps 2 and 3: to the limit 1 and 0; continued 1 + 0.5 + 0.25 = 1.75 and 1.5.
    assert ok["error_vs_truncated"] == pytest.approx([1.0 - 1.0, 4.0 - 0.0])
    assert ok["error_vs_continued"] == pytest.approx([1.0 - 1.75, 4.0 - 1.5])
    on_thread = out[OUTCOMES[2]]
    assert on_thread["error_vs_continued"] == pytest.approx([2.0 - 0.5 * 2.0 - 0.25 * 2.0, 5.0 - 3.0])
    assert on_thread["at_limit"] == pytest.approx({"value": 5.0, "continued_return": 3.0, "bootstrap_error_rms": 2.0})
