"""The detour models a composer needs, learned from design seeds only: a GSE (MDN, 5 components) from the
scripted demonstrations, one outcome model per skill (retrieval of the nearest recorded activation, or a
smooth ``MLPOutcomeModel``) and initiation sets from ``collect_activations`` rollouts."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from skillweave.compose import Composer, ComposerConfig
from skillweave.core.interfaces import StateSpec
from skillweave.dynamics.collect import ExplorationSchedule, collect_activations
from skillweave.dynamics.initiation import InitiationModel
from skillweave.dynamics.outcome import MLPOutcomeModel, OutcomeConfig
from skillweave.dynamics.retrieval import RetrievalModel
from skillweave.scoring.gse import GoalScoreEstimator, GSEConfig
from skillweave.tasks.detour.demonstrator import DEMO_SEQUENCE, demonstrate
from skillweave.tasks.detour.encoder import DetourEncoder
from skillweave.tasks.detour.env import DetourEnv
from skillweave.tasks.detour.library import make_library


def learn_models(demo_seeds: Sequence[int], collection_seeds: Sequence[int], *, model: str = "retrieval",
                 retrieval_k: int = 1, epsilon: float = 0.5, gse_epochs: int = 300, outcome_epochs: int = 150,
                 seed: int = 0) -> dict[str, Any]:
    """Returns ``{"gse", "outcome": {skill: model}, "initiation", "activations": {skill: n}}``; ``model`` is
    ``"retrieval"`` or ``"mlp"`` (hidden 64, 2 members, 3 mixtures)."""
    if model not in ("retrieval", "mlp"):
        raise ValueError(f"detour outcome model must be 'retrieval' or 'mlp', got {model!r}")
    torch.set_num_threads(1)
    lib = make_library()
    demos = demonstrate(list(demo_seeds), lib)
    gse = GoalScoreEstimator(GSEConfig(feature_keys=("observation.state",), vector_hidden=(64, 64), feature_dim=32,
                                       n_mixtures=5, epochs=gse_epochs, input_noise=0.05, seed=seed))
    gse.fit(demos)
    log, init = collect_activations(
        DetourEnv(), lib, DetourEncoder(), list(collection_seeds),
        ExplorationSchedule(epsilon=epsilon, max_activations=8, sequences=(DEMO_SEQUENCE,)),
        max_steps_per_activation=20)
    models: dict[str, Any] = {}
    for n, acts in log.items():
        if model == "retrieval":
            models[n] = RetrievalModel(acts, n_phases=1, k=retrieval_k)
            continue
        m = MLPOutcomeModel(StateSpec(2), OutcomeConfig(hidden=64, ensemble=2, n_mixtures=3,
                                                        epochs=outcome_epochs, seed=seed))
        m.fit(acts)
        models[n] = m
    return {"gse": gse, "outcome": models, "initiation": InitiationModel(init, k=5),
            "activations": {n: len(a) for n, a in log.items()}}


def make_composer(models: dict[str, Any], config: ComposerConfig, planner: Any = None) -> Composer:
    """A composer over the nine skills with the learned models (``planner``: see
    :mod:`skillweave.compose.planning`; ``None``: Eq. 10 or ``config.lookahead``)."""
    lib = make_library()
    for s in lib:
        s.dynamics = models["outcome"][s.name]
    return Composer(lib, models["gse"], DetourEncoder(), config, initiation=models["initiation"], planner=planner)


TIMING_STATES = ((1.0, 3.0), (1.0, 7.0), (5.0, 7.0), (9.0, 7.0), (4.1, 3.0))  # start, the detour, the pocket


def time_decisions(composer: Composer, repeats: int, seed: int = 0) -> dict[str, float]:
    """``composer.decide`` at :data:`TIMING_STATES`, ``repeats`` each after a warm-up: wall clock median,
    minimum (the least disturbed by other load on a shared machine) and p95 [ms], the process's CPU time per
    decision (one thread: what the decision costs whatever else runs on the machine) and mean search nodes."""
    rng = np.random.default_rng(seed)
    ms, cpu, nodes = [], [], []
    for st in TIMING_STATES:
        obs = np.array(st)
        composer.decide(obs, rng)
        for _ in range(repeats):
            c0 = time.process_time()
            d = composer.decide(obs, rng)
            cpu.append(1000.0 * (time.process_time() - c0))
            ms.append(1000.0 * d.seconds)
            nodes.append(d.plan.nodes if d.plan is not None else 0)
    return {"median_ms": float(np.median(ms)), "min_ms": float(np.min(ms)), "p95_ms": float(np.percentile(ms, 95)),
            "cpu_ms_median": float(np.median(cpu)), "nodes_mean": float(np.mean(nodes))}
