"""Scripted demonstrations of the pick-and-place: pick, one route (cycling over the routes), place."""

from __future__ import annotations

import numpy as np

from skillweave.compose.composer import run_activation
from skillweave.core.episode import STATE, Episode
from skillweave.core.skill import Skill
from skillweave.tasks.tabletop.env import TabletopEnv
from skillweave.tasks.tabletop.library import ROUTES

GSE_DIMS = 4  # the goal scorer sees [x, y, holding, placed]; the path summary is the specification's


class _Tap:
    def __init__(self, env: TabletopEnv, frames: list[np.ndarray]) -> None:
        self.env, self.frames = env, frames

    def step(self, action: np.ndarray) -> tuple:
        r = self.env.step(action)
        self.frames.append(np.asarray(r[0], np.float64).copy())
        return r


def sequences(n: int) -> list[tuple[str, ...]]:
    """The skill sequence of demonstration i: pick, route i mod 5, place."""
    routes = list(ROUTES)
    return [("pick", routes[i % len(routes)], "place") for i in range(n)]


def demonstrate(seeds: list[int], skills: list[Skill], max_steps: int = 80) -> list[Episode]:
    """One demonstration per reset seed, frames ``observation.state`` = the first ``GSE_DIMS`` dimensions."""
    by_name = {s.name: s for s in skills}
    out = []
    for seed, seq in zip(seeds, sequences(len(seeds))):
        env = TabletopEnv()
        obs, _ = env.reset(seed=int(seed))
        rng = np.random.default_rng(int(seed))
        frames = [obs.copy()]
        done = False
        for name in seq:
            obs, _, done, _, _ = run_activation(by_name[name], _Tap(env, frames), obs, rng, max_steps)
        if not done:
            raise RuntimeError(f"the scripted tabletop demonstration did not place the object (seed {seed})")
        out.append(Episode({STATE: np.stack(frames)[:, :GSE_DIMS]}, {"seed": int(seed), "skills": list(seq)}))
    return out
