"""Measurements on the random walk: activations the Eq. 10 composer needs to reach the goal."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from skillweave.compose import Composer, ComposerConfig
from skillweave.core import IdentityEncoder
from skillweave.core.interfaces import Dynamics, GoalScorer
from skillweave.core.results import rate_with_interval
from skillweave.tasks.random_walk.env import RandomWalkEnv
from skillweave.tasks.random_walk.library import make_thesis_skills


def composed_walks(n_states: int, seeds: Sequence[int], config: ComposerConfig,
                   scorer: Callable[[int], GoalScorer], dynamics: dict[str, Dynamics] | None = None,
                   noise: float = 0.0) -> dict[str, Any]:
    """Median / mean activations and the success rate (95% Wilson interval) of the composer over the
    thesis controllers on walks ``seeds``; ``scorer(seed)`` gives each walk's goal scorer. The controllers
    keep their analytic dynamics with prediction noise ``noise`` unless ``dynamics`` (name → model)
    replaces them (then ``n_training_seeds`` is 1: one data seed fitted them)."""
    acts, ok = [], []
    for k in seeds:
        skills = make_thesis_skills(n_states, noise if dynamics is None else 0.0)
        if dynamics is not None:
            for s in skills:
                s.dynamics = dynamics[s.name]
        tr = Composer(skills, scorer(k), IdentityEncoder(), config).run(RandomWalkEnv(n_states), seed=k)
        ok.append(tr.success)
        acts.append(tr.n_activations)
    return {
        "median_activations": float(np.median(acts)),
        "mean_activations": float(np.mean(acts)),
        **rate_with_interval(int(np.sum(ok)), len(ok)),
        "n_seeds": len(seeds),
        "n_training_seeds": 0 if dynamics is None else 1,
    }
