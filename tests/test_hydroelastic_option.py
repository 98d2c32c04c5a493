"""`sdf.contact_model="hydroelastic"`: both thread meshes become Newton hydroelastic shapes, the
collision pipeline gets Newton's hydroelastic settings, and any of its buffer overflows latches
for `check_capacity` (Newton only prints them). The SDFs, and so the contact itself, need CUDA:
this checks the shapes, the settings and the latch on the CPU."""

import newton
import numpy as np
import pytest
import warp as wp

from warp_nutbolt.config.sim import ConfigError, SdfParams, SimConfig
from warp_nutbolt.kernels.overflow import latch_hydroelastic_overflow_kernel
from warp_nutbolt.sim.thread_models import sdf as sdf_model
from warp_nutbolt.sim.thread_models.helix import HelixThread


@pytest.mark.parametrize("model, hydroelastic", [("point", False), ("hydroelastic", True)])
def test_the_thread_meshes_are_hydroelastic_only_under_that_model(model, hydroelastic):
    # The shapes' own config: Newton refuses a hydroelastic mesh without its SDF, which only CUDA builds.
    shape = sdf_model._thread_shape_config(SimConfig(sdf=SdfParams(contact_model=model, hydroelastic_stiffness=3e10)))
    assert shape.is_hydroelastic == hydroelastic
    assert shape.kh == pytest.approx(3e10)
    flags = shape.flags
    assert bool(flags & newton.ShapeFlags.HYDROELASTIC) == hydroelastic


def test_the_pipeline_gets_hydroelastic_settings_only_from_the_sdf_thread_under_that_model():
    hydro = SimConfig(sdf=SdfParams(contact_model="hydroelastic", hydroelastic_buffer_multiplier=3))
    settings = sdf_model.SdfThread.hydroelastic_config(hydro)
    assert (settings.buffer_mult_broad, settings.buffer_mult_iso, settings.buffer_mult_contact) == (3, 3, 3)
    assert sdf_model.SdfThread.hydroelastic_config(SimConfig()) is None
    assert HelixThread.hydroelastic_config(hydro) is None


def _latch(counts: list[int], capacities: list[int], insert_failures: int) -> int:
    arrays = [wp.array([c], dtype=wp.int32, device="cpu") for c in counts]
    inputs = [x for pair in zip(arrays, capacities) for x in pair] + [wp.array([insert_failures], dtype=wp.int32, device="cpu")]
    seen = wp.zeros(1, dtype=wp.int32, device="cpu")
    wp.launch(latch_hydroelastic_overflow_kernel, dim=1, inputs=inputs, outputs=[seen], device="cpu")
    return int(seen.numpy()[0])


def test_the_latch_sets_on_any_stage_over_its_capacity_or_a_refused_insert():
    capacities = [10, 20, 30, 40, 50, 60]
    assert _latch(capacities, capacities, 0) == 0  # full is not over
    for stage in range(6):
        counts = list(capacities)
        counts[stage] += 1
        assert _latch(counts, capacities, 0) == 1
    assert _latch(list(np.array(capacities) // 2), capacities, 1) == 1


@pytest.mark.parametrize(
    "field, value, message",
    [("contact_model", "soft", "sdf.contact_model='soft'.*allowed: point, hydroelastic"), ("hydroelastic_buffer_multiplier", 0, "an integer of at least 1"), ("hydroelastic_stiffness", 0.0, "must be positive")],
)
def test_bad_hydroelastic_settings_are_refused(field, value, message):
    with pytest.raises(ConfigError, match=message):
        SimConfig(sdf=SdfParams(**{field: value}))
