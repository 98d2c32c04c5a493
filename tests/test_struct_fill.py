"""fill_struct: every field of a kernel's constants struct comes from its parameters dataclass or
is passed derived; a field with no source, or a derived value the struct lacks, is refused."""

import dataclasses

import pytest
import warp as wp

from warp_nutbolt.config.task import RewardParams
from warp_nutbolt.sim.struct_fill import StructSourceError, fill_struct
from warp_nutbolt.tasks.kernel_specs import reward_spec


@wp.struct
class TwoFields:
    gain: float
    enabled: int


@dataclasses.dataclass
class GainOnly:
    gain: float = 2.5


def test_reward_spec_takes_each_field_from_its_source():
    params = dataclasses.replace(RewardParams(), tl_band=0.031, nt1_sign=-1.0, im_near_nut_only=True, bb_max_after_separation=False, held_over_c_radius=0.0123)
    spec = reward_spec(params, time_reward=True, pitch=0.002, progress_floor=0.05)
    assert spec.tl_band == pytest.approx(0.031) and spec.nt1_sign == -1.0
    assert spec.im_near_nut_only == 1 and spec.bb_max_after_separation == 0 and spec.time_reward == 1
    assert spec.held_over_c_radius == pytest.approx(0.0123)
    assert spec.progress_per_m == pytest.approx(params.progress_per_turn / 0.002)
    assert spec.progress_floor == pytest.approx(0.05)
    assert spec.im_pre_separation == int(params.im_gate == "pre_separation")


def test_a_field_without_a_source_or_a_stray_derived_value_is_refused():
    s = fill_struct(TwoFields, GainOnly(), enabled=True)
    assert s.gain == 2.5 and s.enabled == 1
    with pytest.raises(StructSourceError, match="no source for field.s. enabled"):
        fill_struct(TwoFields, GainOnly())
    with pytest.raises(StructSourceError, match="has no field.s. gains"):
        fill_struct(TwoFields, GainOnly(), enabled=0, gains=1.0)
