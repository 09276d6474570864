"""The KeyDoor models a composer needs, learned from design seeds only: a Goal Score Estimator on the
progress features of 5 demonstrations, one retrieval outcome model per skill and initiation sets from
``collect_activations`` rollouts (the demonstrated sequences with ε-random choices)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from skillweave.compose import Composer, ComposerConfig
from skillweave.core.episode import Episode
from skillweave.dynamics.collect import ExplorationSchedule, collect_activations
from skillweave.dynamics.initiation import InitiationModel
from skillweave.dynamics.retrieval import RetrievalModel
from skillweave.scoring.gse import GoalScoreEstimator, GSEConfig
from skillweave.tasks.keydoor.demonstrator import demonstrations
from skillweave.tasks.keydoor.encoder import STATE_SPEC, make_encoder, make_scorer, progress_features
from skillweave.tasks.keydoor.env import STATE_KEY, KeyDoorEnv
from skillweave.tasks.keydoor.library import SKILL_NAMES, make_library

# the discrete-skills reproduction's settings: 10 phases per activation, 16 samples, 20 activations
KEYDOOR_COMPOSER = ComposerConfig(horizon=10, n_samples=16, max_activations=20, max_steps_per_activation=100,
                                  no_applicable="stop")


def learn_models(demo_seeds: Sequence[int], collection_seeds: Sequence[int], *, horizon: int = 10,
                 retrieval_k: int = 5, epsilon: float = 0.3, gse_epochs: int = 200, seed: int = 0,
                 max_steps_per_activation: int = 100) -> dict[str, Any]:
    """Returns ``{"scorer", "outcome": {skill: RetrievalModel}, "initiation", "activations": {skill: n}}``;
    ``scorer`` is the GSE over planning states (via :func:`make_scorer`)."""
    rng = np.random.default_rng(seed)
    demos = demonstrations(list(demo_seeds), rng, 0.1)
    gse = GoalScoreEstimator(GSEConfig(feature_keys=(STATE_KEY,), epochs=gse_epochs, input_noise=0.3, seed=seed))
    gse.fit([Episode({STATE_KEY: progress_features(e[STATE_KEY])}, e.metadata) for e in demos])
    env = KeyDoorEnv()
    seqs = tuple(tuple(e.metadata["skills"]) for e in demos)
    log, init = collect_activations(env, make_library(env), make_encoder(), list(collection_seeds),
                                    ExplorationSchedule(epsilon, 10, seqs), max_steps_per_activation)
    missing = sorted(set(SKILL_NAMES) - set(log))
    if missing:
        raise RuntimeError(f"the collection never ran {missing}; collect more episodes or raise epsilon")
    return {"scorer": make_scorer(gse), "initiation": InitiationModel(init, k=5),
            "outcome": {n: RetrievalModel(log[n], horizon, retrieval_k, STATE_SPEC) for n in SKILL_NAMES},
            "activations": {n: len(a) for n, a in log.items()}}


def make_composer(models: dict[str, Any], env: KeyDoorEnv, config: ComposerConfig,
                  planner: Any = None) -> Composer:
    """A composer over the library acting in ``env`` with the learned models (``planner``: see
    :mod:`skillweave.compose.planning`; ``None``: Eq. 10)."""
    return Composer(make_library(env, models["outcome"]), models["scorer"], make_encoder(), config,
                    initiation=models["initiation"], planner=planner)
