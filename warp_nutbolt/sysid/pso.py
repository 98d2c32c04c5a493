"""A particle swarm over the search coordinates; every particle is one world of an ArmBatch."""

from __future__ import annotations

import time

import numpy as np


def particle_swarm(cost, dim: int, bound: float, particles: int, iterations: int, seed: int = 0, x0=None, inertia: float = 0.7, c1: float = 1.5, c2: float = 1.5, on_iteration=None) -> dict:
    """Minimise cost(X [P, D]) -> [P] within [-bound, bound]^D; particle 0 starts at x0.
    `on_iteration(result_so_far)` is called after every iteration (and after the first
    evaluation), so that a long run cut off midway leaves its best point behind."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-bound, bound, size=(particles, dim))
    if x0 is not None:
        x[0] = x0
    v = np.zeros_like(x)
    start = time.perf_counter()
    c = cost(x)
    best_x, best_c = x.copy(), c.copy()
    g = int(np.argmin(best_c))
    history = [float(best_c[g])]

    def result(done: int) -> dict:
        return {"x": best_x[g].copy(), "cost": float(best_c[g]), "history": history, "iterations": done, "wall_s": time.perf_counter() - start}

    if on_iteration:
        on_iteration(result(0))
    for k in range(iterations):
        r1, r2 = rng.random(x.shape), rng.random(x.shape)
        v = inertia * v + c1 * r1 * (best_x - x) + c2 * r2 * (best_x[g] - x)
        v = np.clip(v, -bound, bound)
        x = np.clip(x + v, -bound, bound)
        c = cost(x)
        better = c < best_c
        best_x[better], best_c[better] = x[better], c[better]
        g = int(np.argmin(best_c))
        history.append(float(best_c[g]))
        if on_iteration:
            on_iteration(result(k + 1))
    return result(iterations)
