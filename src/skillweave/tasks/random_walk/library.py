"""The five random-walk controllers of §3.4.1 and their (optionally noisy) analytic dynamics.

Reading of β (THESIS-NOTES): β is the probability of *continuing* each step, so policy 1 (β = 0.9) runs
~10 steps per activation and progresses furthest, as §3.5.1 reports. The dynamics model D_ω predicts
where the world is after n steps *of this controller*, including its own termination: once the
controller stops, the state stays put for the remaining lookahead steps.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import gymnasium as gym
import numpy as np

from skillweave.compose import Composer, ComposerConfig
from skillweave.core import IdentityEncoder
from skillweave.core.skill import Skill

Direction = Literal["right", "left", "random"]


@dataclass(frozen=True)
class RandomWalkSkillSpec:
    name: str
    direction: Direction
    continue_prob: float


#: The thesis's controller library: (1-3) right with β = 0.9, 0.5, 0.2; (4) random; (5) left with β = 0.5.
#: The random policy's β is not given; 0.5 is used.
THESIS_SKILLS: tuple[RandomWalkSkillSpec, ...] = (
    RandomWalkSkillSpec("right_b0.9", "right", 0.9),
    RandomWalkSkillSpec("right_b0.5", "right", 0.5),
    RandomWalkSkillSpec("right_b0.2", "right", 0.2),
    RandomWalkSkillSpec("random_b0.5", "random", 0.5),
    RandomWalkSkillSpec("left_b0.5", "left", 0.5),
)


class RandomWalkDynamics:
    """Analytic D_ω^n of a random-walk controller, with optional prediction noise.

    Args:
        direction: the controller's action.
        continue_prob: β, probability of continuing after each step.
        n_states: N of the walk (the goal is N + 1; the left wall at 1).
        noise: p, probability that a sampled n-step prediction is replaced by a uniformly random state
            in [1, N + 1] (the thesis's "falsely predicting the current state").
    """

    def __init__(self, direction: Direction, continue_prob: float, n_states: int, noise: float = 0.0) -> None:
        if not 0.0 <= continue_prob <= 1.0 or not 0.0 <= noise <= 1.0:
            raise ValueError("continue_prob and noise must lie in [0, 1]")
        self.direction = direction
        self.continue_prob = continue_prob
        self.n_states = n_states
        self.noise = noise

    def sample(self, states: np.ndarray, n_steps: int, n_samples: int, rng: np.random.Generator) -> np.ndarray:
        """array (B, 1) -> array (B, n_samples, n_steps, 1) of predicted states."""
        states = np.asarray(states, dtype=np.float64)
        B = states.shape[0]
        if B * n_samples == 1 and states.shape == (1, 1):
            return self._sample_one(float(states[0, 0]), n_steps, rng)
        pos = np.repeat(states[:, None, 0], n_samples, axis=1)
        alive = np.ones((B, n_samples), dtype=bool)
        goal = self.n_states + 1
        out = np.empty((B, n_samples, n_steps, 1))
        for t in range(n_steps):
            if self.direction == "right":
                move = np.ones_like(pos)
            elif self.direction == "left":
                move = -np.ones_like(pos)
            else:
                move = rng.choice([-1.0, 1.0], size=pos.shape)
            moving = alive & (pos < goal)
            pos = np.where(moving, np.clip(pos + move, 1, goal), pos)
            out[:, :, t, 0] = pos
            alive &= rng.random(pos.shape) < self.continue_prob
        if self.noise > 0:
            wrong = rng.random((B, n_samples)) < self.noise
            fake = rng.integers(1, goal + 1, size=(B, n_samples)).astype(np.float64)
            out[:, :, -1, 0] = np.where(wrong, fake, out[:, :, -1, 0])
        return out

    def _sample_one(self, pos: float, n_steps: int, rng: np.random.Generator) -> np.ndarray:
        """:meth:`sample` for one state and one sample with Python floats: the same draws from ``rng`` in
        the same order, so the same predictions bit for bit (tests/tasks/test_random_walk_fast.py checks it
        against the array loop), without the per-step NumPy calls on (1, 1) arrays."""
        goal = float(self.n_states + 1)
        cp = self.continue_prob
        out = [0.0] * n_steps
        alive = True
        if self.direction == "random":
            for t in range(n_steps):
                # rng.choice([-1.0, 1.0]) draws its index with rng.integers(0, 2): the same stream.
                move = 1.0 if rng.integers(0, 2) else -1.0
                if alive and pos < goal:
                    pos = min(max(pos + move, 1.0), goal)
                out[t] = pos
                u = rng.random()  # drawn every step, alive or not, as the array loop does
                alive = alive and u < cp
        else:
            move = 1.0 if self.direction == "right" else -1.0
            us = rng.random(n_steps).tolist()  # n_steps draws of one value each: the same stream
            for t in range(n_steps):
                if alive and pos < goal:
                    pos = min(max(pos + move, 1.0), goal)
                out[t] = pos
                alive = alive and us[t] < cp
        if self.noise > 0:
            wrong = rng.random() < self.noise
            fake = float(rng.integers(1, int(goal) + 1))
            if wrong:
                out[-1] = fake
        return np.array(out, dtype=np.float64).reshape(1, 1, n_steps, 1)


class RandomWalkSkill(Skill):
    """A random-walk controller: always applicable in non-terminal states, terminates w.p. 1 − β."""

    def __init__(self, spec: RandomWalkSkillSpec, n_states: int, dynamics_noise: float = 0.0) -> None:
        super().__init__(
            spec.name,
            observation_space=gym.spaces.Discrete(n_states + 2),
            action_space=gym.spaces.Discrete(2),
            dynamics=RandomWalkDynamics(spec.direction, spec.continue_prob, n_states, dynamics_noise),
        )
        self.spec = spec
        self.n_states = n_states

    def observe(self, shared_state: int) -> int:
        return int(shared_state)

    def act(self, observation: int) -> int:
        if self.spec.direction == "right":
            return 1
        if self.spec.direction == "left":
            return 0
        return int(self.rng.integers(2))

    def can_start(self, shared_state: int) -> bool:
        return 1 <= int(shared_state) <= self.n_states

    def termination(self, shared_state: int) -> float:
        return 1.0 - self.spec.continue_prob


def make_thesis_skills(n_states: int, dynamics_noise: float = 0.0) -> list[RandomWalkSkill]:
    """The five controllers of §3.4.1 for an ``n_states`` walk."""
    return [RandomWalkSkill(spec, n_states, dynamics_noise) for spec in THESIS_SKILLS]


def oracle_composer(n_states: int, dyn_noise: float, goal_noise: float, seed: int,
                    config: ComposerConfig) -> Composer:
    """The Eq. 10 composer over the five thesis controllers with noisy oracle models: dynamics noise p
    (``dyn_noise``) and goal-score noise q (``goal_noise``, drawn from ``default_rng([seed, 1])``)."""
    from skillweave.scoring.oracle import ProgressOracle  # scoring's package pulls in torch: only when asked

    scorer = ProgressOracle(1, n_states + 1, noise=goal_noise, rng=np.random.default_rng([seed, 1]))
    return Composer(make_thesis_skills(n_states, dyn_noise), scorer, IdentityEncoder(), config)
