"""The sdf thread's contact softness (experiments/thread_contact_softness.py, docs/reproduction.md):
MuJoCo's settled contact depth under a steady load against its closed form, and
`sdf.thread_solimp`, which gives the bolt's geoms a solimp and priority so the thread contact
takes it whole. Newton's SDF contact needs CUDA; the contact model and the geom arrays do not."""

import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))
from thread_contact_softness import MUJOCO_DEFAULT_SOLIMP, mixed, settled_depth, simulate_depth  # noqa: E402

from warp_nutbolt.config.sim import ConfigError, SdfParams, SimConfig
from warp_nutbolt.sim.simulator import Simulator
from warp_nutbolt.sim.thread_models.sdf import SdfThread

STIFF = (0.999, 0.9999, 0.0005, 0.5, 2.0)


def test_the_closed_form_at_a_constant_impedance():
    # d(r) = d everywhere when dmin = dmax: r = (1 - d) a0 timeconst^2 dampratio^2 (dmax = d cancels).
    d, a0, tc = 0.95, 30.0, 0.02
    assert settled_depth(a0, (d, d, 0.001, 0.5, 2.0), tc, 1.0) == pytest.approx((1 - d) * a0 * tc**2, rel=1e-9)


def test_a_loaded_contact_settles_where_the_closed_form_says():
    """A sphere of the nut's mass under 30 m/s^2 with the sdf defaults' mixed solimp, at the
    scene's 1/120 s step: 0.44 mm deep, beyond an M16x2 thread's 0.25 mm crest."""
    cfg = SimConfig()
    pair = mixed(cfg.gripper.grip_solimp, MUJOCO_DEFAULT_SOLIMP)
    depth = simulate_depth(30.0, pair, 0.0329, cfg, 0.5)
    assert depth == pytest.approx(settled_depth(30.0, pair, 0.02, 1.0), rel=0.01)
    assert depth > cfg.nut_bolt.pitch / 8


def test_priority_gives_the_contact_the_plane_solimp_alone():
    cfg = SimConfig()
    depth = simulate_depth(100.0, STIFF, 0.0329, cfg, 0.5, sphere_solimp=MUJOCO_DEFAULT_SOLIMP)
    assert depth == pytest.approx(settled_depth(100.0, STIFF, 0.02, 1.0), rel=0.01)
    assert depth < 0.5 * settled_depth(100.0, mixed(STIFF, MUJOCO_DEFAULT_SOLIMP), 0.02, 1.0)


def test_thread_solimp_goes_on_the_bolt_geoms_with_priority():
    """The sdf model's start-up write, run on a CPU (helix) scene's bolt: only the bolt's geoms
    change, in every world, and they outrank every other geom."""
    sim = Simulator(SimConfig(worlds=2, graph_capture=False))
    m = sim.solver.mjw_model
    before_solimp, before_priority = m.geom_solimp.numpy().copy(), m.geom_priority.numpy().copy()
    SdfThread._stiffen_thread_contacts(SimpleNamespace(sim=sim), STIFF)
    shapes = np.concatenate([sim.scene.shape_index(int(s)) for s in sim.scene.layout.bolt_shapes])
    bolt = np.isin(sim.solver.mjc_geom_to_newton_shape.numpy(), shapes)
    assert bolt.sum() == 2 * len(sim.scene.layout.bolt_shapes)
    solimp, priority = m.geom_solimp.numpy(), m.geom_priority.numpy()
    np.testing.assert_allclose(solimp[bolt], np.tile(STIFF, (bolt.sum(), 1)), rtol=1e-6)
    np.testing.assert_array_equal(solimp[~bolt], before_solimp[~bolt])
    columns = bolt.any(axis=0)
    assert priority[columns].min() > before_priority.max()
    np.testing.assert_array_equal(priority[~columns], before_priority[~columns])


@pytest.mark.parametrize("bad", [(0.9, 0.8, 0.001, 0.5, 2.0), (0.9, 1.0, 0.001, 0.5, 2.0), (0.9, 0.95, 0.0, 0.5, 2.0), (0.9, 0.95, 0.001, 1.0, 2.0), (0.9, 0.95, 0.001, 0.5, 0.5)])
def test_bad_thread_solimp_is_refused(bad):
    with pytest.raises(ConfigError, match="sdf.thread_solimp"):
        SimConfig(sdf=SdfParams(thread_solimp=bad))
