"""Names of the reproducible thesis experiments and the modules that implement them.

Each module exposes ``make_config(quick: bool, seeds: int | None) -> Config`` and
``run(config, out_dir: Path, backend: SweepBackend) -> dict`` which writes ``NAME.json`` and PNGs.
Modules are imported lazily so ``skillweave --help`` stays fast.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import ModuleType


@dataclass(frozen=True)
class ExperimentEntry:
    name: str
    module: str
    summary: str


EXPERIMENTS: dict[str, ExperimentEntry] = {
    e.name: e
    for e in [
        ExperimentEntry(
            "random-walk",
            "skillweave.experiments.random_walk",
            "§3.5.1 Fig 16-17: Eq. 10 composition on the 19/100-state random walk, noise heatmap, baselines",
        ),
        ExperimentEntry(
            "learned-composition",
            "skillweave.experiments.learned_composition",
            "§3.3 learned GSE (MDN) + per-skill latent dynamics composing planner, DMP and image policy",
        ),
        ExperimentEntry(
            "gear-assembly",
            "skillweave.experiments.gear_assembly",
            "§3.5.2 Tables 1-2, Fig 20: MP/DMP/CNN skills on a MuJoCo Panda gear insertion, composed",
        ),
        ExperimentEntry(
            "sequence-planning",
            "skillweave.experiments.sequence_planning",
            "issue 21.1: beam search and MCTS over skill sequences vs greedy Eq. 10 on a detour task (greedy trap)",
        ),
        ExperimentEntry(
            "skill-discovery",
            "skillweave.experiments.skill_discovery",
            "issue 21.3: skills from LfII salience (segments -> DMP skills) composed vs a hand-built library",
        ),
        ExperimentEntry(
            "specification-aware",
            "skillweave.experiments.specification_aware",
            "issue 21.2: composition that obeys a user type's specification (guard + term), tabletop pick-and-place",
        ),
        ExperimentEntry(
            "specifications",
            "skillweave.experiments.specifications",
            "ch. 4 Fig 28-31, Tables 3-5: specification model, editing, causal links, CP-SAT envelopes",
        ),
        ExperimentEntry(
            "specification-links",
            "skillweave.experiments.specification_links",
            "ch. 4 Table 4 over data randomisations: link rates before / after isolating queries",
        ),
        ExperimentEntry(
            "discrete-skills",
            "skillweave.experiments.discrete_skills",
            "issue 15: KeyDoor grid, 7 skills flipping discrete state; step vs outcome vs retrieval models",
        ),
        ExperimentEntry(
            "lfii-navigation",
            "skillweave.experiments.lfii_navigation",
            "ch. 5 Tables 8-9, Fig 35-36: learning from inverse intervention on 2-D navigation",
        ),
        ExperimentEntry(
            "lfii-inspection",
            "skillweave.experiments.lfii_inspection",
            "ch. 5 Table 10, Fig 36/38: LfII in a VAE latent of a Panda's wrist camera, static and moving parts",
        ),
    ]
}


def get_experiment(name: str) -> ModuleType:
    """Import the module behind experiment ``name``."""
    if name not in EXPERIMENTS:
        raise KeyError(f"unknown experiment {name!r}; known: {', '.join(sorted(EXPERIMENTS))}")
    return importlib.import_module(EXPERIMENTS[name].module)
