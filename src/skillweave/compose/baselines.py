"""Baselines that sequence the same skills without Eq. 10's lookahead.

- :class:`SMDPQLearner`: tabular SMDP Q-learning over options (Sutton, Precup & Singh 1999), the
  options framework the thesis positions itself against. It must *learn* from many episodes what the
  composer gets from a goal scorer and per-skill dynamics at once.
- :func:`run_fixed_policy`: sequence skills by any selection rule (a single skill, uniform random).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from skillweave.compose.composer import run_activation
from skillweave.core.skill import Skill


@dataclass(frozen=True)
class EpisodeStats:
    activations: int
    steps: int
    success: bool


def run_fixed_policy(
    env: gym.Env,
    skills: Sequence[Skill],
    select: Callable[[int, np.random.Generator], int],
    seed: int,
    max_activations: int,
    max_steps_per_activation: int,
) -> EpisodeStats:
    """Run skills chosen by ``select(state_index, rng) -> skill index`` until goal or budget."""
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    steps = 0
    for k in range(max_activations):
        skill = skills[select(int(obs), rng)]
        obs, _, terminated, truncated, info = run_activation(skill, env, obs, rng, max_steps_per_activation)
        steps += skill.result().steps
        if terminated or truncated:
            # The composer's rule: success only on a truthy info["success"], never inferred from termination.
            return EpisodeStats(k + 1, steps, bool(info.get("success", False)) and not truncated)
    return EpisodeStats(max_activations, steps, False)


@dataclass(frozen=True)
class SMDPQConfig:
    """Tabular SMDP Q-learning over options.

    Reward is −1 per option activation (so Q learns minus the activations-to-go); the update is
    Q(s,o) ← Q(s,o) + α [r + γ^k max_o' Q(s',o') − Q(s,o)] with k the option's duration.
    """

    alpha: float = 0.2
    gamma: float = 1.0
    epsilon: float = 0.1
    max_activations: int = 1000
    max_steps_per_activation: int = 1000


class SMDPQLearner:
    """SMDP Q-learning over a discrete state space and a list of options (skills)."""

    def __init__(self, n_obs: int, skills: Sequence[Skill], config: SMDPQConfig | None = None) -> None:
        self.skills = list(skills)
        self.config = config or SMDPQConfig()
        self.q = np.zeros((n_obs, len(self.skills)))

    def _greedy(self, s: int, rng: np.random.Generator) -> int:
        row = self.q[s].tolist()
        total = sum(row)
        if total != total:  # a NaN (or inf - inf): NumPy's rules (max is NaN, nothing ties, choice raises)
            arr = self.q[s]
            return int(rng.choice(np.flatnonzero(arr >= arr.max() - 1e-12)))
        # The same ties in Python floats; rng.choice(best) draws its index as rng.integers(0, len(best)).
        threshold = max(row) - 1e-12
        best = [i for i, v in enumerate(row) if v >= threshold]
        return best[int(rng.integers(0, len(best)))]

    def train_episode(self, env: gym.Env, seed: int) -> EpisodeStats:
        """One ε-greedy training episode with SMDP updates."""
        cfg = self.config
        rng = np.random.default_rng(seed)
        obs, _ = env.reset(seed=seed)
        s = int(obs)
        steps = 0
        for k in range(cfg.max_activations):
            o = int(rng.integers(len(self.skills))) if rng.random() < cfg.epsilon else self._greedy(s, rng)
            skill = self.skills[o]
            obs, _, terminated, truncated, info = run_activation(skill, env, obs, rng, cfg.max_steps_per_activation)
            dur = max(skill.result().steps, 1)
            steps += dur
            s2 = int(obs)
            target = -1.0 + (0.0 if terminated else cfg.gamma**dur * self.q[s2].max())
            self.q[s, o] += cfg.alpha * (target - self.q[s, o])
            s = s2
            if terminated or truncated:
                return EpisodeStats(k + 1, steps, bool(info.get("success", False)))
        return EpisodeStats(cfg.max_activations, steps, False)

    def evaluate(self, env: gym.Env, seeds: Sequence[int]) -> float:
        """Mean activations of the greedy policy over ``seeds`` (budget-capped)."""
        cfg = self.config
        stats = [
            run_fixed_policy(env, self.skills, self._greedy, s, cfg.max_activations, cfg.max_steps_per_activation)
            for s in seeds
        ]
        return float(np.mean([st.activations for st in stats]))
