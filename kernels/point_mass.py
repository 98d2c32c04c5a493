"""A toy task for checking the learner: a point mass in the plane reaches a random goal.

One thread per world does the whole step: move by `max_step` x action (clamped to [-1, 1]),
reward minus the distance to the goal, end at the time limit, keep the final observation and
reset with a fresh seeded start and goal. Observation: position, goal, goal - position and,
optionally, the remaining time.
"""

from __future__ import annotations

import warp as wp


@wp.struct
class PointMassSpec:
    max_step: float
    episode_length: int
    success_radius: float
    time_input: int
    seed: int


@wp.func
def write_obs(spec: PointMassSpec, w: int, p: wp.vec2, g: wp.vec2, step: int, obs: wp.array2d[float]):
    obs[w, 0] = p[0]
    obs[w, 1] = p[1]
    obs[w, 2] = g[0]
    obs[w, 3] = g[1]
    obs[w, 4] = g[0] - p[0]
    obs[w, 5] = g[1] - p[1]
    if spec.time_input != 0:
        obs[w, 6] = float(spec.episode_length - step) / float(spec.episode_length)


@wp.func
def respawn(spec: PointMassSpec, w: int, episode: wp.array[wp.int32], pos: wp.array[wp.vec2], goal: wp.array[wp.vec2]):
    episode[w] += 1
    rng = wp.rand_init(spec.seed + w, episode[w])
    pos[w] = wp.vec2(wp.randf(rng, -1.0, 1.0), wp.randf(rng, -1.0, 1.0))
    goal[w] = wp.vec2(wp.randf(rng, -1.0, 1.0), wp.randf(rng, -1.0, 1.0))


@wp.kernel
def point_mass_reset_kernel(
    spec: PointMassSpec,
    episode: wp.array[wp.int32],
    pos: wp.array[wp.vec2],
    goal: wp.array[wp.vec2],
    step: wp.array[wp.int32],
    obs: wp.array2d[float],
):
    w = wp.tid()
    respawn(spec, w, episode, pos, goal)
    step[w] = 0
    write_obs(spec, w, pos[w], goal[w], 0, obs)


@wp.kernel
def point_mass_step_kernel(
    spec: PointMassSpec,
    actions: wp.array2d[float],
    episode: wp.array[wp.int32],
    pos: wp.array[wp.vec2],
    goal: wp.array[wp.vec2],
    step: wp.array[wp.int32],
    obs: wp.array2d[float],
    final_obs: wp.array2d[float],
    reward: wp.array[float],
    success: wp.array[float],
    truncated: wp.array[wp.bool],
):
    w = wp.tid()
    a = wp.vec2(wp.clamp(actions[w, 0], -1.0, 1.0), wp.clamp(actions[w, 1], -1.0, 1.0))
    p = pos[w] + spec.max_step * a
    g = goal[w]
    pos[w] = p
    step[w] += 1
    d = wp.length(g - p)
    reward[w] = -d
    success[w] = wp.where(d < spec.success_radius, 1.0, 0.0)
    write_obs(spec, w, p, g, step[w], final_obs)
    write_obs(spec, w, p, g, step[w], obs)
    done = step[w] >= spec.episode_length
    truncated[w] = done
    if done:
        respawn(spec, w, episode, pos, goal)
        step[w] = 0
        write_obs(spec, w, pos[w], goal[w], 0, obs)
