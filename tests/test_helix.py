"""The helix thread model against closed-form physics, on a 4-world CPU scene."""

import math

import numpy as np
import pytest

from warp_nutbolt.config.sim import HandEParams, SimConfig
from warp_nutbolt.evaluation.turn_counter import TurnCounter
from warp_nutbolt.sim.simulator import CapacityOverflow, Simulator

CFG = SimConfig(worlds=4)
LEARNABLE_SCENE = SimConfig(worlds=4, integrator="discrete", gripper=HandEParams(stiction=True))
"""The scene of `train --preset learnable-gpu` (at the paper's step): the thread must not change with it."""


def _run(sim, policy_steps):
    """Step and return unwrapped turns (from the nut's own yaw) per world."""
    counter = TurnCounter(sim.nut_pose())
    for _ in range(policy_steps):
        sim.step()
        counter.update(sim.nut_pose())
    return counter.turns


@pytest.fixture()
def sim():
    return Simulator(CFG)


@pytest.mark.parametrize("cfg", [CFG, LEARNABLE_SCENE], ids=["defaults", "discrete-stiction"])
def test_advances_one_pitch_per_turn_at_the_closed_form_speed(cfg):
    sim = Simulator(cfg)
    friction = sim.thread.spec.friction_torque
    excess = 0.001  # [N m] above the thread friction
    sim.set_nut_torque(friction + excess)
    start = sim.nut_pose()
    turns = _run(sim, 40)  # 2 s
    rise = sim.nut_pose()[:, 2] - start[:, 2]
    assert np.all(turns > 1.0)
    assert np.allclose(rise / turns, CFG.nut_bolt.pitch, rtol=0.02)
    # Steady screw speed (tau - T) / c, reached after a transient of I / c = 0.04 s.
    before = sim.thread_turns()
    _run(sim, 4)
    speed = (sim.thread_turns() - before) * 2 * math.pi / (4 * CFG.policy_dt)
    assert np.allclose(speed, excess / CFG.helix.viscous, rtol=0.03)


def test_a_spin_limit_cuts_the_torque_at_that_speed(sim):
    # The torque alone would screw the nut at excess / c = 10 rad/s (above); a limit below that
    # holds it near the limit, one above it changes nothing.
    friction = sim.thread.spec.friction_torque
    excess = 0.001
    sim.set_nut_torque(friction + excess)
    limits = np.array([4.0, 4.0, 20.0, math.inf], dtype=np.float32)
    sim.nut_spin_limit.assign(limits)
    start = sim.nut_pose()
    turns = _run(sim, 40)
    assert np.allclose((sim.nut_pose()[:, 2] - start[:, 2]) / turns, CFG.nut_bolt.pitch, rtol=0.02)
    before = sim.thread_turns()
    _run(sim, 4)
    speed = (sim.thread_turns() - before) * 2 * math.pi / (4 * CFG.policy_dt)
    # Cut each step to I (limit - w) / dt, the torque balances the thread's friction T and c w at
    # w = (I limit / dt - T) / (I / dt + c): below the limit, as a proportional drive settles.
    inertia_over_dt = sim.scene.nut.inertia[2, 2] / CFG.physics_dt
    settled = (inertia_over_dt * 4.0 - friction) / (inertia_over_dt + CFG.helix.viscous)
    assert np.allclose(speed[:2], settled, rtol=0.03) and settled < 4.0
    assert np.allclose(speed[2:], excess / CFG.helix.viscous, rtol=0.03)


def test_holds_still_without_torque_or_below_friction(sim):
    sim.set_nut_torque([0.0, 0.5 * sim.thread.spec.friction_torque, -0.5 * sim.thread.spec.friction_torque, 0.0])
    start = sim.nut_pose()
    _run(sim, 20)
    end = sim.nut_pose()
    assert np.all(np.abs(sim.thread_turns()) < 1e-4)
    assert np.allclose(end[:, :3], start[:, :3], atol=1e-6)  # gravity does not back-drive the thread


def test_torque_in_one_world_moves_only_that_world(sim):
    start_q = sim.state_0.body_q.numpy().copy()
    sim.set_nut_torque([0.0, 0.0, 0.0, 0.01])
    _run(sim, 10)
    nut = sim.indices.nut_body.numpy()
    end_q = sim.state_0.body_q.numpy()
    assert np.array_equal(end_q[nut[:3]], start_q[nut[:3]])
    assert sim.thread_turns()[3] > 0.5


def _near_the_top(sim, world, below=0.3):
    """Put `world`'s nut `below` rad short of separation (the thread angle is our state)."""
    spec = sim.thread.spec
    angles = sim.thread.thread_angle.numpy()
    angles[world] = (spec.separation_height - spec.start_height) / spec.lead - below
    sim.thread.thread_angle.assign(angles)


def _turn_off_the_top(sim, world):
    """Drive `world`'s nut with a torque just over the thread friction until it leaves the
    thread (at most 60 steps), then take the torque off."""
    torque = np.zeros(sim.cfg.worlds)
    torque[world] = sim.thread.spec.friction_torque + 0.0002
    sim.set_nut_torque(torque.tolist())
    for _ in range(60):
        sim.step()
        if sim.thread.engaged.numpy()[world] == 0:
            break
    sim.set_nut_torque(0.0)


def test_separates_at_the_top_then_falls_freely():
    spec = CFG.nut_bolt
    sim = Simulator(CFG.replace(substeps=1))  # watch every physics step
    _near_the_top(sim, 1)
    _turn_off_the_top(sim, 1)
    assert sim.thread.engaged.numpy().tolist() == [1, 0, 1, 1]
    assert sim.nut_pose()[1, 2] >= spec.separation_height - 1e-6
    # Once free, the thread friction is off in the solver.
    spin = sim.thread.spin_dof.numpy()
    assert sim.solver.mjw_model.dof_frictionloss.numpy()[1, spin[1]] == 0.0
    # Move it off the axis at rest so it cannot re-thread, then watch the fall: z'' = -g.
    q, qd = sim.state_0.joint_q.numpy(), sim.state_0.joint_qd.numpy()
    q[sim.indices.nut_coord.numpy()[1]] += 0.05
    qd[sim.indices.nut_dof.numpy()[1] : sim.indices.nut_dof.numpy()[1] + 6] = 0.0
    sim.state_0.joint_q.assign(q)
    sim.state_0.joint_qd.assign(qd)
    heights = []
    for _ in range(3):
        sim.step()
        heights.append(sim.nut_pose()[1, 2])
    h = np.array(heights)
    accel = (h[2] - 2 * h[1] + h[0]) / sim.cfg.policy_dt**2
    assert abs(accel + 9.81) < 0.02 * 9.81
    assert sim.thread.engaged.numpy()[1] == 0


def test_free_nut_rethreads_when_it_comes_down_on_the_axis():
    spec = CFG.nut_bolt
    sim = Simulator(CFG.replace(substeps=1))
    _near_the_top(sim, 0, below=0.1)
    _turn_off_the_top(sim, 0)
    assert sim.thread.engaged.numpy()[0] == 0
    # Lift it 5 mm on the axis, at rest, and let go: it drops onto the top turn and catches.
    q, qd = sim.state_0.joint_q.numpy(), sim.state_0.joint_qd.numpy()
    q[sim.indices.nut_coord.numpy()[0] + 2] += 0.005
    qd[sim.indices.nut_dof.numpy()[0] : sim.indices.nut_dof.numpy()[0] + 6] = 0.0
    sim.state_0.joint_q.assign(q)
    sim.state_0.joint_qd.assign(qd)
    caught = False
    for _ in range(30):
        sim.step()
        caught |= bool(sim.thread.engaged.numpy()[0])
    assert caught and sim.thread.engaged.numpy()[0] == 1
    pose = sim.nut_pose()[0]
    assert spec.separation_height - spec.pitch < pose[2] < spec.separation_height
    assert np.hypot(pose[0], pose[1]) < 1e-6


def test_disabled_world_is_left_to_the_solver(sim):
    # The mask switches the thread model off for world 2 only: its nut drops through to the ground.
    sim.thread.enabled.assign(np.array([1, 1, 0, 1], dtype=np.int32))
    _run(sim, 20)
    z = sim.nut_pose()[:, 2]
    assert z[2] < 0.01 and np.allclose(z[[0, 1, 3]], CFG.nut_bolt.start_nut_height, atol=1e-6)


def test_contact_overflow_fails_loudly():
    # Two contacts per world cannot hold a nut lying on the ground: the step must not go on silently.
    sim = Simulator(CFG.replace(contacts_per_world=2))
    sim.thread.enabled.fill_(0)
    with pytest.raises(CapacityOverflow, match="contacts_per_world"):
        for _ in range(20):
            sim.step()
        sim.check_capacity()


def test_dropped_mesh_contacts_fail_loudly():
    """Newton reports reduction overflow only in slot 2 of its contact counters (and a printed
    warning); the simulator latches it and check_capacity raises, naming the knob to turn."""
    import warp as wp

    from warp_nutbolt.kernels.overflow import latch_reduction_overflow_kernel

    sim = Simulator(CFG)
    sim.step()
    sim.check_capacity()  # a clean helix scene drops nothing
    wp.launch(latch_reduction_overflow_kernel, dim=1, inputs=[wp.array([0, 0, 7, 0], dtype=wp.int32)], outputs=[sim.reduction_overflow_seen])
    with pytest.raises(CapacityOverflow, match="triangle_pairs_per_world"):
        sim.check_capacity()


def test_a_nut_let_go_at_the_threads_end_is_not_caught_a_pitch_lower():
    """Just released and left at rest on the axis, the nut's turn puts it at the thread's end,
    not on it: it stays free and falls under gravity (from rest, one semi-implicit Euler step of
    1/120 s moves it g dt^2 = 0.68 mm), where catching it a turn lower at once dropped it by a
    pitch (2 mm)."""
    spec = CFG.nut_bolt
    sim = Simulator(CFG.replace(substeps=1))
    _near_the_top(sim, 2, below=0.1)
    _turn_off_the_top(sim, 2)
    assert sim.thread.engaged.numpy()[2] == 0
    qd = sim.state_0.joint_qd.numpy()
    qd[sim.indices.nut_dof.numpy()[2] : sim.indices.nut_dof.numpy()[2] + 6] = 0.0
    sim.state_0.joint_qd.assign(qd)
    before = sim.nut_pose()[2, 2]
    sim.step()
    drop = before - sim.nut_pose()[2, 2]
    assert sim.thread.engaged.numpy()[2] == 0
    assert 0.0 < drop < 0.5 * spec.pitch, drop
    assert drop == pytest.approx(9.81 * sim.cfg.policy_dt**2, rel=0.05)
