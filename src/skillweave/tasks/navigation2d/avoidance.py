"""Salience option 1 on the 2-D navigation task: the GP policy tabulated on a grid and vectorised
counterfactual rollouts with pushes (1e5 in parallel), used by the LfII and the skill-discovery reproductions."""

from __future__ import annotations

import numpy as np

from skillweave.envs.navigation2d import NavigationTask
from skillweave.interact.interventions import InterventionConfig, attractor_step, limit_norm
from skillweave.interact.policy import GPPolicy


class GridPolicy:
    """π tabulated on a grid per task phase and bilinearly interpolated (cheap for 1e5 parallel rollouts)."""

    def __init__(self, policy: GPPolicy, task: NavigationTask, step: float):
        (xl, xh), (yl, yh) = task.bounds
        # π is ~0 beyond |y| = 2.5 (no data; RBF mean reverts), so the grid stops a little past it.
        yl, yh = max(yl, -3.0), min(yh, 3.0)
        self.xs = np.arange(xl, xh + step, step)
        self.ys = np.arange(yl, yh + step, step)
        self.step, self.x0, self.y0 = step, xl, yl
        gx, gy = np.meshgrid(self.xs, self.ys, indexing="ij")
        flat = np.column_stack([gx.ravel(), gy.ravel()])
        tables = []
        for k in range(task.n_targets):
            a = policy.predict(np.column_stack([flat, np.full(len(flat), float(k))]))
            tables.append(a.reshape(len(self.xs), len(self.ys), -1))
        self.table = np.stack(tables)  # (n_phases, nx, ny, 2)

    def __call__(self, pos: np.ndarray, phase: np.ndarray) -> np.ndarray:
        fx = np.clip((pos[:, 0] - self.x0) / self.step, 0, len(self.xs) - 1.000001)
        fy = np.clip((pos[:, 1] - self.y0) / self.step, 0, len(self.ys) - 1.000001)
        ix, iy = fx.astype(int), fy.astype(int)
        wx, wy = (fx - ix)[:, None], (fy - iy)[:, None]
        p = np.minimum(phase, self.table.shape[0] - 1)
        t = self.table
        return (
            (1 - wx) * (1 - wy) * t[p, ix, iy]
            + wx * (1 - wy) * t[p, ix + 1, iy]
            + (1 - wx) * wy * t[p, ix, iy + 1]
            + wx * wy * t[p, ix + 1, iy + 1]
        )


class NavAvoidanceSimulator:
    """Option-1 rollouts: start (0, U(±π/2)); at a random step push with the training intervention
    (magnitude M, k steps, same attractor) in a random direction; π continues from wherever it is."""

    def __init__(self, grid: GridPolicy, task: NavigationTask, icfg: InterventionConfig, horizon: int, push_until: int):
        self.grid, self.task, self.icfg, self.horizon, self.push_until = grid, task, icfg, horizon, push_until

    def rollout(self, n: int, centers: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        task, icfg = self.task, self.icfg
        pos = task.sample_start(rng, n)
        phase = np.zeros(n, dtype=int)
        t_push = rng.integers(0, self.push_until, size=n)
        theta = rng.uniform(-np.pi, np.pi, size=n)
        target = icfg.magnitude * np.column_stack([np.cos(theta), np.sin(theta)])
        offset = np.zeros((n, 2))
        c_sq = (centers**2).sum(1)[None]
        min_d2 = np.full((n, centers.shape[0]), np.inf)
        idx = np.arange(n)  # rollouts still running (finished ones are dropped from the arrays)
        for t in range(self.horizon):
            d2 = (pos**2).sum(1)[:, None] - 2.0 * pos @ centers.T + c_sq
            min_d2[idx] = np.minimum(min_d2[idx], d2)
            live = phase < task.n_targets
            if not live.all():
                idx, pos, phase, t_push, target, offset = (v[live] for v in (idx, pos, phase, t_push, target, offset))
                if idx.size == 0:
                    break
            a = self.grid(pos, phase)
            pushing = (t >= t_push) & (t < t_push + icfg.window)
            if pushing.any():
                ap = limit_norm(
                    attractor_step(a[pushing], target[pushing], offset[pushing], icfg.gain), icfg.max_action_norm
                )
                a[pushing] = ap
                offset[pushing] += ap
            pos = task.clip(pos + a)
            phase = task.advance(pos, phase)
        success = np.ones(n, dtype=bool)
        success[idx] = phase >= task.n_targets
        return np.sqrt(np.maximum(min_d2, 0.0)), success
