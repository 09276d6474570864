"""The KeyDoor models a composer needs, learned from design seeds only: a Goal Score Estimator on the
progress features of 5 demonstrations, one retrieval outcome model per skill and initiation sets from
``collect_activations`` rollouts (the demonstrated sequences with ε-random choices)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from skillweave.compose import Composer, ComposerConfig
from skillweave.core.episode import Episode
from skillweave.dynamics.activations import Activations
from skillweave.dynamics.collect import ExplorationSchedule, collect_activations
from skillweave.dynamics.initiation import InitiationData, InitiationModel
from skillweave.dynamics.retrieval import RetrievalModel
from skillweave.scoring.gse import GoalScoreEstimator, GSEConfig
from skillweave.tasks.keydoor.demonstrator import demonstrations
from skillweave.tasks.keydoor.encoder import STATE_SPEC, make_encoder, make_scorer, progress_features
from skillweave.tasks.keydoor.env import STATE_KEY, KeyDoorEnv
from skillweave.tasks.keydoor.library import SKILL_NAMES, make_library

# the discrete-skills reproduction's settings: 10 phases per activation, 16 samples, 20 activations
KEYDOOR_COMPOSER = ComposerConfig(horizon=10, n_samples=16, max_activations=20, max_steps_per_activation=100,
                                  no_applicable="stop")


def gse_episode(demo: Episode) -> Episode:
    """A demonstration as the estimator's training episode: its progress features per frame."""
    return Episode({STATE_KEY: progress_features(demo[STATE_KEY])}, demo.metadata)


@dataclass
class KeyDoorData:
    """What every KeyDoor model is learned from: the demonstrations (``heldout``: diagnostics only), the
    Goal Score Estimator fitted on ``demos``' progress features, each skill's recorded activations and the
    initiation data of the collection."""

    demos: list[Episode]
    heldout: list[Episode]
    gse: GoalScoreEstimator
    activations: dict[str, Activations]
    initiation: InitiationData


def learn_data(demo_seeds: Sequence[int], collection_seeds: Sequence[int], *, heldout_seeds: Sequence[int] = (),
               detour: float = 0.1, gse: GSEConfig | None = None, epsilon: float = 0.3, max_activations: int = 10,
               max_steps_per_activation: int = 100, seed: int = 0) -> KeyDoorData:
    """Demonstrations of ``demo_seeds`` (then of ``heldout_seeds``, from the same ``seed``-ed stream) → GSE
    (``gse``; default 200 epochs, input noise 0.3, ``seed``); ``collect_activations`` on ``collection_seeds``
    (the demonstrated sequences with ε-random choices, ``max_activations`` per episode)."""
    rng = np.random.default_rng(seed)
    demos = demonstrations(list(demo_seeds), rng, detour)
    held = demonstrations(list(heldout_seeds), rng, detour) if heldout_seeds else []
    cfg = gse or GSEConfig(feature_keys=(STATE_KEY,), epochs=200, input_noise=0.3, seed=seed)
    estimator = GoalScoreEstimator(cfg)
    estimator.fit([gse_episode(e) for e in demos])
    env = KeyDoorEnv()
    seqs = tuple(tuple(e.metadata["skills"]) for e in demos)
    log, init = collect_activations(env, make_library(env), make_encoder(), list(collection_seeds),
                                    ExplorationSchedule(epsilon, max_activations, seqs), max_steps_per_activation)
    missing = sorted(set(SKILL_NAMES) - set(log))
    if missing:
        raise RuntimeError(f"the collection never ran {missing}; collect more episodes or raise epsilon")
    return KeyDoorData(demos, held, estimator, log, init)


def learn_models(demo_seeds: Sequence[int], collection_seeds: Sequence[int], *, horizon: int = 10,
                 retrieval_k: int = 5, epsilon: float = 0.3, gse_epochs: int = 200, seed: int = 0,
                 max_steps_per_activation: int = 100) -> dict[str, Any]:
    """Returns ``{"scorer", "outcome": {skill: RetrievalModel}, "initiation", "activations": {skill: n}}``;
    ``scorer`` is the GSE over planning states (via :func:`make_scorer`)."""
    data = learn_data(demo_seeds, collection_seeds, epsilon=epsilon, seed=seed,
                      gse=GSEConfig(feature_keys=(STATE_KEY,), epochs=gse_epochs, input_noise=0.3, seed=seed),
                      max_steps_per_activation=max_steps_per_activation)
    log = data.activations
    return {"scorer": make_scorer(data.gse), "initiation": InitiationModel(data.initiation, k=5),
            "outcome": {n: RetrievalModel(log[n], horizon, retrieval_k, STATE_SPEC) for n in SKILL_NAMES},
            "activations": {n: len(a) for n, a in log.items()}}


def make_composer(models: dict[str, Any], env: KeyDoorEnv, config: ComposerConfig,
                  planner: Any = None) -> Composer:
    """A composer over the library acting in ``env`` with the learned models (``planner``: see
    :mod:`skillweave.compose.planning`; ``None``: Eq. 10)."""
    return Composer(make_library(env, models["outcome"]), models["scorer"], make_encoder(), config,
                    initiation=models["initiation"], planner=planner)
