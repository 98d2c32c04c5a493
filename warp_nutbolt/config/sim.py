"""Frozen configuration of the physical world: robot, gripper, nut/bolt and simulation.

Every number that shapes the scene lives here, in SI units (metres, kilograms, seconds,
radians, newtons). Variants are presets of these dataclasses, never branches in the code.
Defaults are the paper's system-identified values ("Can Policy Learning with Time Limits be
used for Contact-rich Industrial Manipulation?", Sec. II-A).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from warp_nutbolt.assets.nut_bolt_mesh import MESH_DETAILS
from warp_nutbolt.config.errors import ConfigError
from warp_nutbolt.sim.memory_preflight import MAX_WORLDS
from warp_nutbolt.sim.thread_models import REGISTRY as THREAD_MODEL_REGISTRY

THREAD_MODELS = tuple(THREAD_MODEL_REGISTRY)
DEVICES = ("cpu", "cuda")
COMMAND_PROFILES = ("min-jerk", "jerk-limited")


@dataclass(frozen=True)
class UR5eParams:
    """UR5e kinematics (public DH table), limits and identified dynamics."""

    dh_d: tuple[float, ...] = (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)
    """DH offsets d_i along the previous z axis [m], joints 1..6."""
    dh_a: tuple[float, ...] = (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)
    """DH lengths a_i along the new x axis [m]."""
    dh_alpha: tuple[float, ...] = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)
    """DH twists alpha_i about the new x axis [rad]."""
    joint_lower: tuple[float, ...] = (-2 * math.pi, -2 * math.pi, -math.pi, -2 * math.pi, -2 * math.pi, -2 * math.pi)
    """Joint lower limits [rad]; the elbow is limited to +-pi, the others to +-2 pi."""
    joint_upper: tuple[float, ...] = (2 * math.pi, 2 * math.pi, math.pi, 2 * math.pi, 2 * math.pi, 2 * math.pi)
    """Joint upper limits [rad]."""
    velocity_limit: float = math.radians(180.0)
    """Per-joint speed limit [rad/s] (UR5e: 180 deg/s on every joint)."""
    command_profile: str = "min-jerk"
    """How each 20 Hz joint command becomes the physics steps' PD targets: "min-jerk" (a quintic
    from rest to rest within the policy step, far beyond a real arm's acceleration) or
    "jerk-limited" (tracked within profile_velocity, _acceleration and _jerk,
    warp_nutbolt/sim/jerk_limited.py: the targets export-trajectory then sends a real arm unchanged)."""
    profile_velocity: float = 1.0
    """Joint speed bound of the jerk-limited profile [rad/s] (export-trajectory's default)."""
    profile_acceleration: float = 4.0
    """Joint acceleration bound of the jerk-limited profile [rad/s^2] (export-trajectory's default)."""
    profile_jerk: float = 40.0
    """Joint jerk bound of the jerk-limited profile [rad/s^3] (export-trajectory's default)."""
    effort_limit: tuple[float, ...] = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
    """Joint torque limits [N m]."""
    link_masses: tuple[float, ...] = (3.768, 7.958, 2.746, 1.269, 1.200, 0.315)
    """Identified masses of links 1..6 [kg]."""
    stiffness: tuple[float, float] = (24868.0, 5652.27)
    """Identified PD stiffness [N m/rad] for joints 1-3 and joints 4-6."""
    friction: tuple[float, float] = (2.0, 0.1)
    """Identified joint friction [N m] for joints 1-3 and joints 4-6."""
    damping: tuple[float, float] = (600.0, 40.0)
    """PD damping [N m s/rad] for joints 1-3 and 4-6, near critical for the arm's reflected inertia."""
    link_radii: tuple[float, ...] = (0.075, 0.06, 0.05, 0.045, 0.045, 0.04)
    """Capsule radii of links 1..6 [m], from the UR5e's public outline."""
    armature: tuple[float, float] = (0.2, 0.1)
    """Reflected rotor inertia [kg m^2] for joints 1-3 and 4-6. The gearboxes' real value; it also
    keeps the stiff drives of the light wrist stable at the paper's 1/120 s step."""

    def _group(self, pair: tuple[float, float], j: int) -> float:
        return pair[0 if j < 3 else 1]

    def joint_stiffness(self, j: int) -> float:
        return self._group(self.stiffness, j)

    def joint_damping(self, j: int) -> float:
        return self._group(self.damping, j)

    def joint_friction(self, j: int) -> float:
        return self._group(self.friction, j)

    def joint_armature(self, j: int) -> float:
        return self._group(self.armature, j)


@dataclass(frozen=True)
class HandEParams:
    """Robotiq Hand-E parallel gripper, built from boxes."""

    mass: float = 1.399
    """Identified gripper mass [kg] (housing plus both fingers)."""
    finger_mass: float = 0.05
    """Mass of each finger [kg], included in `mass`."""
    body_half_extents: tuple[float, float, float] = (0.0375, 0.045, 0.05)
    """Housing half sizes (x, y along the stroke, z along the tool axis) [m]."""
    stroke_per_finger: float = 0.025
    """Travel of each finger from closed to open [m] (50 mm total stroke)."""
    grip_force: float = 130.0
    """Maximum force of each finger [N]."""
    finger_speed: float = 0.15
    """Maximum finger speed [m/s]."""
    finger_acceleration: float = 1.0
    """Finger acceleration bound of the jerk-limited command profile [m/s^2] (half the exported
    total opening's)."""
    finger_jerk: float = 10.0
    """Finger jerk bound of the jerk-limited command profile [m/s^3]."""
    finger_stiffness: float = 8000.0
    """Finger position-drive stiffness [N/m]; a target 12 mm inside the nut squeezes ~100 N."""
    finger_damping: float = 100.0
    """Finger drive damping [N s/m]."""
    finger_armature: float = 0.5
    """Reflected inertia of each finger's drive train [kg]."""
    pad_half_extents: tuple[float, float, float] = (0.0105, 0.003, 0.008)
    """Finger pad half sizes: x across (21 mm wide), y along the stroke (6 mm thick), z along the
    tool axis (16 mm tall, short enough to clear the bolt head while gripping a 13 mm nut) [m]."""
    tcp_offset: float = 0.146
    """Tool centre point (between the fingertip pads) beyond the flange along the tool axis [m]."""
    pad_friction: float = 1.0
    """Coulomb friction coefficient of the finger pads against steel [-]."""
    stiction: bool = False
    """Hold a nut that both pads touch with a weld to the gripper's housing, the pads' friction off
    meanwhile (sim/grip_stiction.py): MuJoCo's friction holds velocity, not position, and a nut
    squeezed by pads that swing with the wrist creeps out of them at coarse steps (docs/grip.md).
    Needs integrator "discrete": implicitfast solves the pads' contacts without the finger drives
    and at 1/120 s the fingers break loose round the welded nut."""
    grip_solimp: tuple[float, ...] = (0.99, 0.999, 0.0005, 0.5, 2.0)
    """MuJoCo impedance of pad and nut contacts (d0, dmax, width, mid, power) [-]: MuJoCo's default
    (0.9, 0.95, 0.001) lets the squeezing pads sink millimetres into the nut (docs/grip.md)."""


@dataclass(frozen=True)
class NutBoltSpec:
    """ISO metric nut and hex bolt, generated procedurally (see assets/nut_bolt_mesh.py)."""

    major_diameter: float = 0.016
    """Nominal (major) thread diameter D [m]; M16."""
    pitch: float = 0.002
    """Thread pitch P [m]; the nut advances one pitch per turn."""
    right_hand: bool = True
    """Right-hand thread: a positive turn about the bolt's +z axis raises the nut."""
    nut_across_flats: float = 0.024
    """Nut width across flats [m]."""
    nut_height: float = 0.013
    """Nut height [m]."""
    shank_length: float = 0.025
    """Threaded shank length above the head [m]."""
    head_across_flats: float = 0.024
    """Bolt head width across flats [m]."""
    head_height: float = 0.010
    """Bolt head height [m]."""
    radial_clearance: float = 0.0001
    """Radial gap between the nut's and the bolt's thread flanks [m]."""
    segments_per_turn: int = 48
    """Mesh resolution around the axis (a multiple of 12 puts the hex corners on vertices)."""
    nut_density: float = 7850.0
    """Steel density [kg/m^3]."""
    start_height: float = 0.006
    """Gap between the head's top and the nut's bottom face at the start [m]."""

    @property
    def thread_top(self) -> float:
        """Height of the shank's top above the bolt's base [m]."""
        return self.head_height + self.shank_length

    @property
    def separation_height(self) -> float:
        """Nut-centre height above the bolt base at which the last thread lets go [m]."""
        return self.thread_top + 0.5 * self.nut_height

    @property
    def start_nut_height(self) -> float:
        """Nut-centre height above the bolt base at the start [m]."""
        return self.head_height + self.start_height + 0.5 * self.nut_height


@dataclass(frozen=True)
class HelixParams:
    """Our CPU/CUDA thread model: the engaged nut slides along the bolt's helix."""

    flank_friction: float = 0.05
    """Coulomb friction coefficient on the thread flanks [-] (oiled steel; as SdfParams)."""
    prevailing_torque: float = 0.0
    """Extra torque to turn, independent of load [N m] (a lock nut's insert; 0 for a plain nut)."""
    viscous: float = 0.0001
    """Viscous thread friction [N m s/rad] (the oil film)."""
    friction_solimp: tuple[float, ...] = (0.999, 0.9999, 0.001, 0.5, 2.0)
    """MuJoCo impedance of the thread's friction loss (d0, dmax, width, mid, power) [-]."""
    engage_radius: float = 0.0015
    """A free nut re-threads when its centre is within this distance of the bolt axis [m]."""
    engage_tilt: float = 0.15
    """... and its axis within this angle of the bolt's [rad]."""


@dataclass(frozen=True)
class SdfParams:
    """Newton SDF mesh contact between nut and bolt (CUDA only)."""

    thread_mesh: str = "coarse"
    """Level of detail of the nut's and the bolt's collision meshes (`assets.nut_bolt_mesh.MESH_DETAILS`):
    "fine", rows P/N apart; "coarse", only the thread profile's corner points on each of the N
    columns, the same surface with about 11x fewer triangles, which the narrow phase's cost
    follows (docs/performance.md). The viewer and the USD export show the fine mesh either way.
    With "fine", a grasp needs more than the default `triangle_pairs_per_world`."""
    max_resolution: int = 512
    narrow_band: tuple[float, float] = (-0.005, 0.005)
    contact_gap: float = 0.005
    """Distance below which the thread meshes (and the pads on the nut's mesh) report a contact [m].
    The narrow phase's work grows with it; 1 mm was faster, but the grasp check lost a nut with
    it, so the default keeps a margin over how far the pads move between two collision runs
    (the sdf candidates' study, docs/performance.md, "The sdf thread's defaults")."""
    thread_friction: float = 0.05
    """Steel-on-steel (oiled) friction coefficient on the thread flanks [-]."""
    thread_solimp: tuple[float, float, float, float, float] | None = None
    """MuJoCo solimp (dmin, dmax, width, midpoint, power) of the bolt's geom, which is then given
    priority so that the nut-bolt contact takes it whole (None: MuJoCo's default on the bolt,
    mixed half and half with the nut's). Under a steady load the thread sinks in by about
    (1 - d) a0 timeconst^2: on the defaults 0.4 N on the nut presses a flank one crest width
    (0.25 mm) in, with (0.999, 0.9999, 0.0005, 0.5, 2) 37 N
    (experiments/thread_contact_softness.py, docs/reproduction.md, "The sdf thread")."""
    contacts_per_world: int = 500
    """Contact and constraint capacity per world; overflow raises, never drops silently."""
    triangle_pairs_per_world: int = 16384
    """Narrow-phase triangle-pair and contact-reduction budget per world: 1.8x over the worst
    seen on a GPU under random actions, where Newton's default and 4,096 per world overflowed
    (docs/performance.md, "Contact capacity"); check_capacity raises if it is still too small."""
    contact_model: str = "point"
    """How the thread meshes meet (`SDF_CONTACT_MODELS`). "point": Newton's mesh-SDF contact, a
    point per mesh edge near the other mesh's surface. "hydroelastic": Newton's pressure-field
    contact (`example_nut_bolt_hydro`), a patch where the two meshes' SDF pressure fields balance,
    its stiffness `hydroelastic_stiffness`. Not the default: slower than "point" at the same
    fidelity, and its buffers grow with the worlds until they outgrow the GPU (docs/performance.md)."""
    hydroelastic_stiffness: float = 1e11
    """Hydroelastic pressure per unit depth, Newton's `kh` [Pa/m]: its nut-and-bolt example's (1e10 cocked the nut)."""
    hydroelastic_buffer_multiplier: int = 1
    """Newton's hydroelastic buffers (broad phase, iso-surface, face contacts) at this many times
    its own estimates; an overflow raises in `check_capacity`, which then says to raise it."""
    grip_shape: str = "mesh"
    """What the finger pads meet on the nut. "mesh": the threaded mesh itself, through its SDF.
    "prism": the helix scene's convex hex prism of the outer flats (`thread_models.grip_prism`),
    the thread mesh then meeting the bolt alone, so that the two thread models differ in the
    thread only. The best helix-trained policy's grip failed on "mesh" (docs/reproduction.md)."""


@dataclass(frozen=True)
class SceneConfig:
    """Placement of the robot and the bolt, and the start pose."""

    bolt_position: tuple[float, float, float] = (0.45, 0.10, 0.0)
    """Bolt base position in the robot base frame [m] (bolt axis along +z)."""
    ik_seed: tuple[float, ...] = (math.pi, -1.9, 1.6, -1.3, -math.pi / 2, 0.0)
    """Elbow-up seed [rad] from which the IK finds the start pose (tool down, above the nut)."""
    start_finger_opening: float = 0.02
    """Opening of each finger in the start pose [m]."""
    start_tcp_clearance: float = 0.06
    """Height of the tool centre point above the nut centre in the start pose [m]."""
    world_spacing: float = 0.0
    """Distance between replicated worlds [m]. Zero: every world at one origin (Newton's broad
    phase pairs shapes within a world only), so a world computes the same floats whatever batch it
    is in and trial i of an eval replays alone bit for bit. Spaced apart, the worlds' different
    global offsets round differently in float32, and a lone world drifts from its batch twin
    (docs/performance.md, "World spacing")."""


@dataclass(frozen=True)
class SimConfig:
    """Everything the simulator needs; one instance builds one batched scene."""

    worlds: int = 4
    device: str = "cpu"
    thread: str = "helix"
    physics_dt: float = 1.0 / 120.0
    """Physics step [s] (paper: 1/120 s)."""
    substeps: int = 6
    """Physics steps per policy step (paper: 20 Hz policy)."""
    collide_every: int | None = None
    """Run the collision pipeline on every k-th physics step of a policy step (1: on every one).
    Between runs the solver keeps the last contact set and recomputes each contact's distance and
    position from the bodies' poses (Newton's path for an unchanged contact generation), so the
    narrow phase, most of an sdf step (docs/performance.md), runs substeps / k times; a contact
    that would appear in between waits for the next run. None: the thread model's default (its
    registry entry's `collide_every`: 1 for helix, 2 for sdf), at most `substeps`."""
    solver_iterations: int = 20
    solver_ls_iterations: int = 50
    impratio: float = 1.0
    """MuJoCo's friction-to-normal impedance ratio (elliptic cones; 1, its default): above 1 soft
    friction slips less under a tangential load. At 10 no grip measured here changed (docs/grip.md)."""
    contacts_per_world: int = 96
    """Rigid contact capacity per world for the helix model (finger pads, nut, ground)."""
    contact_gap: float = 0.002
    """Distance below which two shapes report a (speculative) contact [m]; the helix scene's own."""
    integrator: str = "implicitfast"
    """SolverMuJoCo's integrator (`INTEGRATORS`). "implicitfast" solves the contacts in the mass
    metric M, then applies the drives' implicit damping. "discrete" (MuJoCo's discrete step map)
    solves them in the implicit update's metric, M + h D + h^2 K, so the contact forces allow for
    how the drives move the fingers within the step: on the helix thread it holds the nut at
    least as well at every step measured. Not the default: on the sdf thread nuts pass through
    the thread with it (docs/grip.md). Speculative contacts need "implicitfast" or "euler"."""
    speculative_contacts: bool = False
    """Give the solver a normal constraint for every contact candidate still apart (Newton's
    speculative contacts), bounding its closing speed by gap / physics_dt: without it a pad that
    lifts off the nut for a step is driven freely by its grip drive and lands millimetres deep.
    Off by default: they do not save the grip under exploration and halve the sdf thread's
    physics rate (docs/grip.md)."""
    speculative_gap_max: float = 0.01
    """Cap on the velocity-grown contact detection gap [m] with `speculative_contacts`: shapes
    closing fast are paired up to this far apart, so one step's travel never skips a contact."""
    graph_capture: bool = True
    deterministic_contacts: bool | None = None
    """Sort each physics step's contacts (Newton's `deterministic`), so that a world's contacts,
    its constraint rows and the solver's sums come in an order the other worlds do not change: on
    the CPU trial i of an evaluation then plays as its seed alone (tests/test_world_index.py).
    None: the thread model's default (its registry entry's `sorts_contacts`: on for helix)."""
    robot: UR5eParams = field(default_factory=UR5eParams)
    gripper: HandEParams = field(default_factory=HandEParams)
    nut_bolt: NutBoltSpec = field(default_factory=NutBoltSpec)
    helix: HelixParams = field(default_factory=HelixParams)
    sdf: SdfParams = field(default_factory=SdfParams)
    scene: SceneConfig = field(default_factory=SceneConfig)

    def __post_init__(self) -> None:
        validate(self)

    @property
    def policy_dt(self) -> float:
        return self.physics_dt * self.substeps

    @property
    def sorts_contacts(self) -> bool:
        """Whether contacts are sorted: `deterministic_contacts`, or its default for the thread."""
        if self.deterministic_contacts is None:
            return THREAD_MODEL_REGISTRY[self.thread].sorts_contacts
        return self.deterministic_contacts

    @property
    def collision_interval(self) -> int:
        """Physics steps from one collision run to the next: `collide_every` or the thread's."""
        if self.collide_every is None:
            return min(THREAD_MODEL_REGISTRY[self.thread].collide_every, self.substeps)
        return self.collide_every

    def replace(self, **changes) -> SimConfig:
        return dataclasses.replace(self, **changes)


INTEGRATORS = ("discrete", "implicitfast", "euler")
"""`SimConfig.integrator`'s choices: SolverMuJoCo's less RK4 and implicit, which nothing here uses."""
SPECULATIVE_INTEGRATORS = ("implicitfast", "euler")
"""The integrators SolverMuJoCo accepts with speculative contacts."""
SDF_GRIP_SHAPES = ("mesh", "prism")
SDF_CONTACT_MODELS = ("point", "hydroelastic")
"""`SdfParams.grip_shape`'s choices."""

NEWTON_SORTED_TRIANGLE_PAIRS_MAX = (1 << 20) - 1
"""Newton packs a mesh-contact reducer's buffer index into 20 bits of a sorted contact's id, so
with sorting its triangle-pair buffer, shared by all worlds, holds at most this many."""


def validate(cfg: SimConfig) -> None:
    """Raise ConfigError naming the field and its allowed values."""
    if cfg.thread not in THREAD_MODEL_REGISTRY:
        raise ConfigError(f"thread={cfg.thread!r} is not a thread model; allowed: {', '.join(THREAD_MODEL_REGISTRY)}")
    if cfg.device.split(":")[0] not in DEVICES:
        raise ConfigError(f"device={cfg.device!r} is not supported; allowed: cpu, cuda or cuda:N")
    needs_cuda = THREAD_MODEL_REGISTRY[cfg.thread].needs_cuda
    if needs_cuda and not cfg.device.startswith("cuda"):
        raise ConfigError(
            f"thread={cfg.thread!r} needs CUDA ({needs_cuda}; not {cfg.device!r}); "
            "use thread='helix', our thread model for CPU and CUDA, or device='cuda'"
        )
    if cfg.robot.command_profile not in COMMAND_PROFILES:
        raise ConfigError(f"robot.command_profile={cfg.robot.command_profile!r} is not a command profile; allowed: {', '.join(COMMAND_PROFILES)}")
    bounds = {"robot.profile_velocity": cfg.robot.profile_velocity, "robot.profile_acceleration": cfg.robot.profile_acceleration,
              "robot.profile_jerk": cfg.robot.profile_jerk, "gripper.finger_speed": cfg.gripper.finger_speed,
              "gripper.finger_acceleration": cfg.gripper.finger_acceleration, "gripper.finger_jerk": cfg.gripper.finger_jerk}  # fmt: skip
    for name, value in bounds.items():
        if not value > 0.0:
            raise ConfigError(f"{name}={value!r} must be positive")
    if not isinstance(cfg.worlds, int) or cfg.worlds < 1 or cfg.worlds > MAX_WORLDS:
        raise ConfigError(f"worlds={cfg.worlds!r} must be a whole number from 1 to {MAX_WORLDS:,} (the most one simulator builds)")
    if cfg.substeps < 1:
        raise ConfigError(f"substeps={cfg.substeps!r} must be at least 1")
    every = cfg.collide_every
    if every is not None and (not isinstance(every, int) or isinstance(every, bool) or not 1 <= every <= cfg.substeps):
        raise ConfigError(f"collide_every={every!r} must be an integer from 1 to substeps ({cfg.substeps}), or null for the thread's default")
    if not isinstance(cfg.speculative_contacts, bool):
        raise ConfigError(f"speculative_contacts={cfg.speculative_contacts!r} must be true or false")
    if not cfg.impratio >= 1.0:  # also refuses NaN
        raise ConfigError(f"impratio={cfg.impratio!r} must be at least 1 (MuJoCo's default)")
    if cfg.integrator not in INTEGRATORS:
        raise ConfigError(f"integrator={cfg.integrator!r} is not an integrator; allowed: {', '.join(INTEGRATORS)}")
    if cfg.speculative_contacts and cfg.integrator not in SPECULATIVE_INTEGRATORS:
        raise ConfigError(f"speculative_contacts=true needs integrator={' or '.join(map(repr, SPECULATIVE_INTEGRATORS))} "
                          f"(SolverMuJoCo refuses them with {cfg.integrator!r}); set integrator='implicitfast' or speculative_contacts=false")
    if cfg.gripper.stiction and cfg.integrator != "discrete":
        raise ConfigError(f"gripper.stiction=true needs integrator='discrete': under {cfg.integrator!r} the fingers break loose round the welded nut (docs/grip.md); set integrator='discrete' or gripper.stiction=false")
    if cfg.speculative_contacts and cfg.thread == "sdf" and cfg.sdf.contact_model == "hydroelastic":
        raise ConfigError(
            "speculative_contacts=true does not work with sdf.contact_model='hydroelastic' (Newton 1.8 does not generate "
            "speculative hydroelastic contacts); use sdf.contact_model='point' or speculative_contacts=false"
        )
    gap_max = cfg.speculative_gap_max
    if isinstance(gap_max, bool) or not isinstance(gap_max, (int, float)) or not 0.0 <= gap_max < math.inf:
        raise ConfigError(f"speculative_gap_max={gap_max!r} must be a finite distance of at least 0 [m]")
    if not (0.0 < cfg.physics_dt <= 0.05):
        raise ConfigError(f"physics_dt={cfg.physics_dt!r} must lie in (0, 0.05] s")
    pairs = cfg.worlds * cfg.sdf.triangle_pairs_per_world
    if cfg.thread == "sdf" and cfg.sorts_contacts and pairs > NEWTON_SORTED_TRIANGLE_PAIRS_MAX:
        raise ConfigError(
            f"deterministic_contacts=true on the sdf thread needs worlds x sdf.triangle_pairs_per_world <= "
            f"{NEWTON_SORTED_TRIANGLE_PAIRS_MAX:,} (Newton's sorted mesh-contact reduction), not {pairs:,}; "
            "use fewer worlds or deterministic_contacts=false"
        )
    if cfg.sdf.thread_mesh not in MESH_DETAILS:
        raise ConfigError(f"sdf.thread_mesh={cfg.sdf.thread_mesh!r} is not a mesh detail; allowed: {', '.join(MESH_DETAILS)}")
    if cfg.sdf.contact_model not in SDF_CONTACT_MODELS:
        raise ConfigError(f"sdf.contact_model={cfg.sdf.contact_model!r} is not a contact model; allowed: {', '.join(SDF_CONTACT_MODELS)}")
    if not isinstance(cfg.sdf.hydroelastic_buffer_multiplier, int) or cfg.sdf.hydroelastic_buffer_multiplier < 1:
        raise ConfigError(f"sdf.hydroelastic_buffer_multiplier={cfg.sdf.hydroelastic_buffer_multiplier!r} must be an integer of at least 1")
    if not cfg.sdf.hydroelastic_stiffness > 0.0:
        raise ConfigError(f"sdf.hydroelastic_stiffness={cfg.sdf.hydroelastic_stiffness!r} must be positive [Pa/m]")
    imp = cfg.sdf.thread_solimp
    if imp is not None and not (0.0 < imp[0] <= imp[1] < 1.0 and imp[2] > 0.0 and 0.0 < imp[3] < 1.0 and imp[4] >= 1.0):
        raise ConfigError(f"sdf.thread_solimp={list(imp)} needs 0 < dmin <= dmax < 1, width > 0, 0 < midpoint < 1 and power >= 1, e.g. [0.999, 0.9999, 0.0005, 0.5, 2]")
    if cfg.sdf.grip_shape not in SDF_GRIP_SHAPES:
        raise ConfigError(f"sdf.grip_shape={cfg.sdf.grip_shape!r} is not a grip shape; allowed: {', '.join(SDF_GRIP_SHAPES)}")
    spec = cfg.nut_bolt
    if spec.segments_per_turn % 12 or spec.segments_per_turn < 12:
        raise ConfigError(f"nut_bolt.segments_per_turn={spec.segments_per_turn} must be a multiple of 12")
    if spec.pitch <= 0.0 or spec.pitch > 0.25 * spec.major_diameter:
        raise ConfigError(f"nut_bolt.pitch={spec.pitch} must lie in (0, D/4]")
    if spec.nut_across_flats <= spec.major_diameter:
        raise ConfigError("nut_bolt.nut_across_flats must exceed nut_bolt.major_diameter")
    if spec.nut_across_flats >= 2 * cfg.gripper.stroke_per_finger:
        raise ConfigError("nut_bolt.nut_across_flats must be smaller than the gripper's 2 x stroke_per_finger")
