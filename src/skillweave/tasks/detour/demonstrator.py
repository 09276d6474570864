"""Scripted demonstrations of the detour: north, east, east, south, dock."""

from __future__ import annotations

import numpy as np

from skillweave.compose.composer import run_activation
from skillweave.core.episode import STATE, Episode
from skillweave.core.skill import Skill
from skillweave.tasks.detour.encoder import DetourEncoder
from skillweave.tasks.detour.env import DetourEnv

DEMO_SEQUENCE = ("N", "E", "E", "S", "dock")


class _Tap:
    """Env pass-through that records the planning state after every step."""

    def __init__(self, env: DetourEnv, encoder: DetourEncoder, frames: list[np.ndarray]) -> None:
        self.env, self.encoder, self.frames = env, encoder, frames

    def step(self, action: np.ndarray) -> tuple:
        r = self.env.step(action)
        self.frames.append(self.encoder.encode(r[0]))
        return r


def demonstrate(seeds: list[int], skills: list[Skill], max_steps: int = 40) -> list[Episode]:
    """One demonstration per reset seed: frames ``observation.state`` after every step (and the start)."""
    by_name = {s.name: s for s in skills}
    enc = DetourEncoder()
    out = []
    for seed in seeds:
        env = DetourEnv()
        obs, _ = env.reset(seed=int(seed))
        rng = np.random.default_rng(int(seed))
        frames = [enc.encode(obs)]
        tap = _Tap(env, enc, frames)
        done = False
        for name in DEMO_SEQUENCE:
            obs, _, done, _, _ = run_activation(by_name[name], tap, obs, rng, max_steps)
            if done:
                break
        if not done:
            raise RuntimeError(f"the scripted detour demonstration did not reach the goal (seed {seed})")
        out.append(Episode({STATE: np.stack(frames)}, {"seed": int(seed), "skills": list(DEMO_SEQUENCE)}))
    return out
