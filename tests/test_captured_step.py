"""CapturedStep runs its launches once eagerly, records them, then replays the graph."""

import numpy as np
import warp as wp

from warp_nutbolt.sim.captured_step import CapturedStep


@wp.kernel
def _add_one(counter: wp.array[wp.int32]):
    wp.atomic_add(counter, 0, 1)


def _counting(capture: bool):
    counter = wp.zeros(1, dtype=wp.int32, device="cpu")
    python_calls = []

    def launches():
        python_calls.append(1)
        wp.launch(_add_one, dim=1, inputs=[counter], device="cpu")

    return CapturedStep(launches, "cpu", capture), counter, python_calls


def test_each_call_runs_the_launches_once_and_python_only_twice():
    step, counter, python_calls = _counting(capture=True)
    for _ in range(5):
        step()
    assert counter.numpy()[0] == 5  # the capture records without running
    assert len(python_calls) == 2  # the eager run and the capture; the rest are graph replays
    assert step.captured


def test_without_capture_every_call_is_eager():
    step, counter, python_calls = _counting(capture=False)
    for _ in range(3):
        step()
    assert counter.numpy()[0] == 3 and len(python_calls) == 3 and not step.captured
    np.testing.assert_array_equal(counter.numpy(), [3])
