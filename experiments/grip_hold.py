"""Does a held nut stay in the pads while the tool turns at random? Per physics step size.

Starts every world from the expert's states just after separation (the curriculum's stage 0: the
nut off the thread, gripped at A_g = -0.5), lifts it 15 mm clear of the bolt, then for `--steps`
policy steps holds the grip and adds Gaussian noise of standard deviation `--noise` to the three
rotation actions only, as a first policy's exploration does. Reports, per world, the steps with
both fingers pressing on the nut and the largest distance of the nut's centre from the tool
centre point. A nut that stays gripped moves a millimetre or two; one that slips out falls away.

    python experiments/grip_hold.py --physics-dt 1/120 1/240 1/480 --noise 0.1 0.37 --out experiments/results/grip_hold.json

`--speculative-contacts` runs the same with `SimConfig.speculative_contacts` on, `--integrator`
with another `SimConfig.integrator` (docs/grip.md).

The controller adds each step's joint increment to the last command, so over many noisy steps
the TCP drifts (docs/grip.md): each world also records how far its TCP moved from where the
noise began, and whether its nut touched the bolt or the ground while still within 10 mm of the
TCP in any physics step (`worlds_lost_after_touching`: lost after such a knock, not while only the
pads held it), and how far its nut slid along the tool axis in the pads from where the noise began
(`axial_creep_mm`, positive away from the flange: docs/grip.md, "Found: the held nut creeps"),
and the least and most gap between its pads after each noisy step (`pad_gap_range_mm`).

`--set KEY=VALUE` sets any other env field (JSON value, dotted for a group, as `train --set`
takes it: e.g. `--set gripper.pad_friction=2.0`).
"""

from __future__ import annotations

import argparse
import json
from fractions import Fraction
from pathlib import Path

import torch
from newton.sensors import SensorContact

from warp_nutbolt.cli.arguments import _put_setting, _setting
from warp_nutbolt.config.sim import COMMAND_PROFILES, INTEGRATORS, SimConfig
from warp_nutbolt.kernels.observations import obs_columns
from warp_nutbolt.tasks.make_env import make_env

POLICY_DT = SimConfig().policy_dt
"""The default policy step (20 Hz); the physics steps per policy step follow from the step size."""


def held_nut_env(physics_dt: float, worlds: int, episode_length: int, seed: int, device: str = "cpu", **overrides):
    """The env whose every world starts from the expert's states just after separation (the
    curriculum's stage 0: the nut off the thread, gripped at A_g = -0.5), at this physics step
    within the default policy step; `overrides` as make_env takes them."""
    return make_env(
        device=device, worlds=worlds, variant="rt-ir", seed=seed, episode_length=episode_length, physics_dt=physics_dt,
        substeps=round(POLICY_DT / physics_dt), curriculum={"stages": [0], "source": "expert", "expert_episodes": 8}, **overrides,
    )  # fmt: skip


def hold_and_lift_actions(worlds: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The grip held at A_g = -0.5, still and lifting at the expert's 1.5 mm per policy step."""
    hold_action = torch.zeros(worlds, 7)
    hold_action[:, 6] = -0.5
    lift = hold_action.clone()
    lift[:, 2] = 0.3
    return hold_action, lift


def after_each_physics_step(sim, read) -> None:
    """Call `read()` after every physics step of `sim` (an env built with graph_capture=False:
    a captured graph would replay the steps without it)."""
    physics_step = sim.physics_step

    def step_then_read(collide: bool = True) -> None:
        physics_step(collide)
        read()

    sim.physics_step = step_then_read


def nut_knock_sensor(env) -> SensorContact:
    """Contact between each world's nut and its bolt or the ground (anything but the gripper)."""
    scene = env.sim.scene
    others = [int(i) for s in scene.layout.bolt_shapes for i in scene.shape_index(s)] + list(range(scene.global_shapes))
    return SensorContact(
        env.sim.model, sensing_bodies=[int(b) for b in scene.body_index(scene.layout.nut_body)], counterpart_shapes=others,
        measure_total=False, request_contact_attributes=False,
    )  # fmt: skip


def tool_axes(sim) -> torch.Tensor:
    """Each world's tool axis (the gripper housing's z) in the world frame, shape (worlds, 3), float64."""
    scene = sim.scene
    housing = torch.from_numpy(sim.state_0.body_q.numpy()[scene.body_index(scene.layout.gripper.housing)]).double()
    x, y, z, w = housing[:, 3:7].unbind(dim=1)
    return torch.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], dim=1)


def nut_along_tool_axis(sim) -> torch.Tensor:
    """Each world's nut centre along the tool axis from the gripper's housing [m], shape (worlds,)."""
    scene = sim.scene
    body_q = torch.from_numpy(sim.state_0.body_q.numpy()).double()
    housing = body_q[scene.body_index(scene.layout.gripper.housing)]
    nut = body_q[scene.body_index(scene.layout.nut_body)]
    return ((nut[:, :3] - housing[:, :3]) * tool_axes(sim)).sum(dim=1)


def hold(
    physics_dt: float, noise: float, worlds: int, steps: int, seed: int, speculative_contacts: bool = False,
    rotation_scale: float | None = None, axes: tuple[int, ...] = (0, 1, 2), integrator: str | None = None,
    hold_pose: bool | None = None, robot: dict | None = None, device: str = "cpu", impratio: float | None = None,
    settings: dict | None = None,
) -> dict:  # fmt: skip
    substeps = round(POLICY_DT / physics_dt)
    # Eager physics steps (no captured graph), so that the knock sensor reads every one of them.
    overrides = {"speculative_contacts": speculative_contacts, "graph_capture": False}
    controller = {k: v for k, v in {"rotation_scale": rotation_scale, "hold_pose": hold_pose}.items() if v is not None}
    given = {"integrator": integrator, "impratio": impratio, "robot": robot or None, "controller": controller or None}
    overrides.update({k: v for k, v in given.items() if v is not None})  # None: the config's default
    for key, value in (settings or {}).items():
        overrides[key] = {**overrides.get(key, {}), **value} if isinstance(value, dict) else value
    env = held_nut_env(physics_dt, worlds, steps + 20, seed, device, **overrides)
    sim = env.sim
    knock = nut_knock_sensor(env)
    touching = torch.zeros(worlds, dtype=torch.bool)

    def sense_knocks() -> None:
        knock.update(sim.state_0, sim.contacts, observables=sim.observables)
        touching.logical_or_(torch.from_numpy(knock.force_matrix.numpy()).reshape(worlds, -1).abs().sum(dim=1) > 0.0)

    after_each_physics_step(sim, sense_knocks)
    cols = obs_columns(env.task_cfg.time_input)
    obs = env.reset()
    hold_action, lift = hold_and_lift_actions(worlds)
    on_device = env.obs_t.device
    for _ in range(10):
        obs, *_ = env.step(lift.to(on_device))
    tcp_start = obs[:, slice(*cols["tcp_position"])].cpu()
    axial_start = nut_along_tool_axis(sim)
    g = torch.Generator().manual_seed(seed)
    grasped = torch.zeros(worlds)
    farthest = torch.zeros(worlds)
    drift = torch.zeros(worlds)
    knocked = torch.zeros(worlds, dtype=torch.bool)
    coords = torch.from_numpy(sim.finger_coords()).long()
    gap_low, gap_high = torch.full((worlds,), float("inf")), torch.full((worlds,), -float("inf"))
    for _ in range(steps):
        a = hold_action.clone()
        kick = noise * torch.randn(worlds, 3, generator=g)
        for axis in axes:
            a[:, 3 + axis] += kick[:, axis]
        touching.zero_()
        obs, _, _, _, extras = env.step(a.clamp(-1.0, 1.0).to(on_device))
        obs = obs.cpu()
        tcp = obs[:, slice(*cols["tcp_position"])]
        offset = obs[:, slice(*cols["nut_position"])] - tcp
        knocked |= touching & (farthest <= 0.01)
        farthest = torch.maximum(farthest, offset.norm(dim=1))
        drift = torch.maximum(drift, (tcp - tcp_start).norm(dim=1))
        grasped += extras.metrics["grasped"].cpu()
        gap = torch.from_numpy(sim.state_0.joint_q.numpy())[coords].sum(dim=1).float()
        gap_low, gap_high = torch.minimum(gap_low, gap), torch.maximum(gap_high, gap)
    lost = farthest > 0.01
    axial_creep = nut_along_tool_axis(sim) - axial_start
    return {
        "physics_dt": physics_dt,
        "substeps": substeps,
        "noise": noise,
        "integrator": env.sim_cfg.integrator,
        "hold_pose": env.task_cfg.controller.hold_pose,
        "command_profile": env.sim_cfg.robot.command_profile,
        "impratio": env.sim_cfg.impratio,
        "settings": settings or {},
        "grasped_steps": grasped.tolist(),
        "max_offset_mm": [round(1000.0 * x, 2) for x in farthest.tolist()],
        "max_tcp_drift_mm": [round(1000.0 * x, 1) for x in drift.tolist()],
        "nut_touched_bolt_or_ground": knocked.tolist(),
        "worlds_lost": int(lost.sum()),
        "worlds_lost_after_touching": int((lost & knocked).sum()),
        "pad_gap_range_mm": [[round(1000.0 * lo, 2), round(1000.0 * hi, 2)] for lo, hi in zip(gap_low.tolist(), gap_high.tolist())],
        "axial_creep_mm": [round(1000.0 * x, 2) for x in axial_creep.tolist()],
        "median_axial_creep_mm_per_step": round(1000.0 * float(axial_creep.median()) / steps, 4),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--physics-dt", nargs="+", type=lambda s: float(Fraction(s)), default=[1 / 120, 1 / 480], help="physics steps [s], e.g. 1/480")
    ap.add_argument("--noise", nargs="+", type=float, default=[0.1, 0.37], help="std of the rotation actions' noise")
    ap.add_argument("--worlds", type=int, default=8)
    ap.add_argument("--steps", type=int, default=25)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--device", default="cpu", help="cpu or cuda (sdf needs cuda)")
    ap.add_argument("--impratio", type=float, default=None, help="SimConfig.impratio (default: SimConfig's)")
    ap.add_argument("--speculative-contacts", action="store_true", help="SimConfig.speculative_contacts on (docs/grip.md)")
    ap.add_argument("--integrator", choices=INTEGRATORS, default=None,
                    help="SimConfig.integrator (default: SimConfig's)")  # fmt: skip
    ap.add_argument("--rotation-scale", type=float, default=None, help="controller.rotation_scale [rad per policy step]; it also changes the expert's start states")
    ap.add_argument("--hold-pose", action=argparse.BooleanOptionalAction, default=None, help="controller.hold_pose (default: TaskConfig's)")
    ap.add_argument("--command-profile", choices=COMMAND_PROFILES, default=None, help="robot.command_profile (default: SimConfig's)")
    ap.add_argument("--profile-bounds", type=float, nargs=3, metavar=("VELOCITY", "ACCELERATION", "JERK"), default=None,
                    help="the jerk-limited profile's bounds [rad/s, rad/s^2, rad/s^3] (default: SimConfig's)")  # fmt: skip
    ap.add_argument("--axes", type=int, nargs="+", default=[0, 1, 2], choices=[0, 1, 2], help="which rotation actions get the noise (0, 1: tilts; 2: about the tool axis)")
    ap.add_argument("--set", dest="settings", action="append", type=_setting, default=[], metavar="KEY=VALUE",
                    help="set another env field, nested with dots, VALUE in JSON (e.g. gripper.pad_friction=2.0); repeatable")  # fmt: skip
    ap.add_argument("--out", type=Path, default=Path("experiments/results/grip_hold.json"))
    args = ap.parse_args()
    settings: dict = {}
    for path, value in args.settings:
        _put_setting(settings, path, value)
    from warp_nutbolt.io.atomic_write import write_json_atomic
    from warp_nutbolt.sim.bench import device_name

    robot = {} if args.command_profile is None else {"command_profile": args.command_profile}
    if args.profile_bounds is not None:
        robot.update(zip(("profile_velocity", "profile_acceleration", "profile_jerk"), args.profile_bounds))
    rows = [
        hold(dt, sigma, args.worlds, args.steps, args.seed, args.speculative_contacts, args.rotation_scale, tuple(args.axes), args.integrator, args.hold_pose, robot, args.device, args.impratio, settings)
        for dt in args.physics_dt for sigma in args.noise
    ]  # fmt: skip
    result = {
        "worlds": args.worlds, "steps": args.steps, "seed": args.seed, "device": device_name(args.device), "speculative_contacts": args.speculative_contacts,
        "rotation_scale": args.rotation_scale, "noisy_axes": args.axes, "robot": robot,
        "lost_means": "nut centre over 10 mm from the TCP", "rows": rows,
    }  # fmt: skip
    write_json_atomic(args.out, result)
    for r in rows:
        print(
            f"dt 1/{round(1 / r['physics_dt'])} s, {r['integrator']}, {r['command_profile']}, hold_pose {r['hold_pose']}, noise {r['noise']}: lost {r['worlds_lost']}/{args.worlds} "
            f"({r['worlds_lost_after_touching']} after the nut touched the bolt or ground), max offset mm {r['max_offset_mm']}, "
            f"axial creep {r['median_axial_creep_mm_per_step']} mm per step (median)"
        )
    print(json.dumps({"written_to": str(args.out)}))


if __name__ == "__main__":
    main()
