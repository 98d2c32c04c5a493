"""The jerk-limited command profile, in NumPy: what the simulator's PD targets do between policy
steps when `robot.command_profile = "jerk-limited"`, and therefore what a real arm is sent.

Every physics step each joint's target (position q, velocity v, acceleration a) moves toward the
policy's latest 20 Hz command r under bounds on speed, acceleration and jerk:

1. the speed wanted is the fastest from which a jerk-limited stop still ends at r,
   `stop_speed(|r - q|)`, capped at the speed bound;
2. the acceleration wanted reaches that speed with the acceleration coming to zero on arrival,
   sign(dv) min(A, sqrt(2 J |dv|));
3. the jerk is what reaches that acceleration in one step, within +-J, and (q, v, a) are
   integrated exactly under it.

Near the command both wants are also capped at what closes the rest in CLOSING_STEPS steps.
Steps 1 and 2 plan with BRAKE times the acceleration and jerk bounds: each stage lags the one
before it, and planning at the full bounds leaves no room to catch up, so the target overshoots
its command and circles it for ever. Step 3 applies the full bounds, so the targets meet them
(the trajectory check's finite differences included) and keep a margin in the plan.

The same law runs on the device as `kernels/jerk_limited.py`, also in float64; this version is
what `export-trajectory` writes, so that a real arm (and `replay-trajectory`) gets the targets
the policy's own simulation had, within float32 rounding, instead of a re-planned path.
"""

from __future__ import annotations

import numpy as np

BRAKE = 0.5
"""Share of the acceleration and jerk bounds the plan (steps 1 and 2) uses: with all of them, or
0.8, a step's target circles its command and never comes to rest; with half it overshoots by a
few mrad and rests (tests/test_jerk_limited.py, docs/reproduction.md)."""


CLOSING_STEPS = 3
"""Near its command the plan closes what is left of the distance (and of the speed) over this
many physics steps at most: the stop law's infinite slope at zero would otherwise flip the jerk
between its bounds every step, and the target would never come to rest."""


def profile_bounds(cfg) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A SimConfig's profile: bounds [7, 3] (speed, acceleration, jerk) for six joints and a
    finger, and the end stops low [7], high [7] (the finger's travel; none for the joints). The
    simulator's ProfileSpec and the exporter both read it from here."""
    robot, grip = cfg.robot, cfg.gripper
    bounds = np.array([[robot.profile_velocity, robot.profile_acceleration, robot.profile_jerk]] * 6 + [[grip.finger_speed, grip.finger_acceleration, grip.finger_jerk]])
    low = np.array([-np.inf] * 6 + [0.0])
    high = np.array([np.inf] * 6 + [grip.stroke_per_finger])
    return bounds, low, high


def stop_speed(distance: np.ndarray, acceleration: np.ndarray, jerk: np.ndarray) -> np.ndarray:
    """The speed from which a stop at zero acceleration, bounded by `acceleration` and `jerk`,
    covers exactly `distance` (elementwise, distance >= 0).

    The stop's velocity is point-symmetric about its middle, so its distance is v T / 2. Below
    v = A^2 / J the acceleration never reaches its bound: T = 2 sqrt(v / J), d = v^1.5 / sqrt(J).
    Above it, T = v / A + A / J and v solves v^2 / (2 A) + v A / (2 J) = d."""
    a, j = acceleration, jerk
    short = np.cbrt(distance * distance * j)
    long = -a * a / (2.0 * j) + np.sqrt(a**4 / (4.0 * j * j) + 2.0 * distance * a)
    return np.where(distance <= a**3 / (j * j), short, long)


def step_profile(state: np.ndarray, command: np.ndarray, bounds: np.ndarray, dt: float) -> np.ndarray:
    """One physics step of the law. state [..., 3] holds (q, v, a) per channel, command [...]
    the policy's command, bounds [..., 3] (speed, acceleration, jerk); returns the new state."""
    q, v, a = state[..., 0], state[..., 1], state[..., 2]
    vmax, amax, jmax = bounds[..., 0], bounds[..., 1], bounds[..., 2]
    # The plan's speed cap leaves room for one step's worth of jerk-limited rounding.
    cap = vmax - jmax * dt * dt
    e = command - q
    close = CLOSING_STEPS * dt
    v_want = np.sign(e) * np.minimum(np.minimum(cap, stop_speed(np.abs(e), BRAKE * amax, BRAKE * jmax)), np.abs(e) / close)
    dv = v_want - v
    a_want = np.sign(dv) * np.minimum(np.minimum(amax, np.sqrt(2.0 * BRAKE * jmax * np.abs(dv))), np.abs(dv) / close)
    j = np.clip((a_want - a) / dt, -jmax, jmax)
    return np.stack(
        [q + v * dt + a * dt * dt / 2.0 + j * dt**3 / 6.0, v + a * dt + j * dt * dt / 2.0, a + j * dt], axis=-1
    )


def at_end_stops(state: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """A channel whose target passed its end stop [low, high] stops there, at rest, as a
    Hand-E finger does at its end of travel (the arm's channels have none: +-inf)."""
    q = state[..., 0]
    out = (q < low) | (q > high)
    if not out.any():
        return state
    state = state.copy()
    state[out] = 0.0
    state[..., 0] = np.clip(q, low, high)
    return state


def profile_targets(
    commands: np.ndarray, start: np.ndarray, bounds: np.ndarray, steps_per_command: int, dt: float,
    low: np.ndarray, high: np.ndarray, settle_steps: int = 0,
) -> np.ndarray:  # fmt: skip
    """The targets [F * steps_per_command + settle, D] the profile gives when command k [F, D]
    holds for `steps_per_command` physics steps from target `start` [D] at rest, each channel
    within its end stops [low, high]; row n is the target of physics step n (so its time is
    (n + 1) dt). Up to `settle_steps` more follow under the last command, until every channel
    has come to rest there."""
    state = np.stack([start, np.zeros_like(start), np.zeros_like(start)], axis=-1).astype(np.float64)
    rows = []
    for command in commands:
        for _ in range(steps_per_command):
            state = at_end_stops(step_profile(state, command, bounds, dt), low, high)
            rows.append(state[:, 0])
    last = np.clip(commands[-1], low, high)
    for _ in range(settle_steps):
        if np.all(np.abs(state[:, 0] - last) <= SETTLED) and np.all(np.abs(state[:, 1:]) <= SETTLED):
            break
        state = at_end_stops(step_profile(state, commands[-1], bounds, dt), low, high)
        rows.append(state[:, 0])
    return np.asarray(rows)


SETTLED = 1e-9
"""Distance [rad or m] and speed and acceleration (in their units) within which a profile has
come to rest at its command."""
