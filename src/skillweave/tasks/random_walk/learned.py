"""Learned models of the random walk: each controller's step dynamics fitted to its own rollouts, and a
Goal Score Estimator fitted to a scripted walker's demonstrations."""

from __future__ import annotations

import numpy as np

from skillweave.compose import run_activation
from skillweave.dynamics import DynamicsTrainConfig, MLPDynamics
from skillweave.envs.recording import FrameRecorder
from skillweave.scoring import GoalScoreEstimator, GSEConfig
from skillweave.tasks.random_walk.demonstrator import STATE_KEY, demonstrations
from skillweave.tasks.random_walk.env import RandomWalkEnv
from skillweave.tasks.random_walk.library import make_thesis_skills


def fit_dynamics(n_states: int, rollouts_per_skill: int, epochs: int, rng: np.random.Generator,
                 seed: int) -> dict[str, MLPDynamics]:
    """One step model per thesis controller, fitted to ``rollouts_per_skill`` activations from random
    starts (reset seeds 0, 1, ...; starts and the controllers' draws from ``rng``)."""
    env = FrameRecorder(RandomWalkEnv(n_states))
    learned: dict[str, MLPDynamics] = {}
    for skill in make_thesis_skills(n_states):
        s, s1 = [], []
        for i in range(rollouts_per_skill):
            obs, _ = env.reset(seed=i, options={"start": int(rng.integers(1, n_states + 1))})
            run_activation(skill, env, obs, rng, 10 * n_states)
            seq = np.asarray(env.frames, dtype=np.float64)
            seq = np.concatenate([seq, seq[-1:]])  # one "stay" per activation: the per-step termination hazard
            s.append(seq[:-1])
            s1.append(seq[1:])
        # K=1: an MDN over the {0, +1} steps fell into a broad single-mode optimum in short training
        m = MLPDynamics(1, 32, n_mixtures=1, seed=seed)
        m.fit(np.concatenate(s)[:, None], np.concatenate(s1)[:, None], DynamicsTrainConfig(epochs=epochs, seed=seed))
        learned[skill.name] = m
    return learned


def fit_goal_scorer(n_states: int, n_demos: int, right_prob: float, rng: np.random.Generator,
                    seed: int) -> GoalScoreEstimator:
    """A Goal Score Estimator on the walk's state, fitted to ``n_demos`` scripted demonstrations."""
    gse = GoalScoreEstimator(GSEConfig(feature_keys=(STATE_KEY,), epochs=200, seed=seed))
    gse.fit(demonstrations(n_states, n_demos, right_prob, rng))
    return gse
