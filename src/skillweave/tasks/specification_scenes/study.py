"""The tabletop study's data randomisations and the reproduction's specification-model settings, shared by
the ``specifications`` and ``specification-links`` reproductions."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from skillweave.core.results import seed_ranges
from skillweave.specify.demonstrators import USER_TYPES
from skillweave.specify.scenes import ITEM_TYPES

if TYPE_CHECKING:  # the splits hold SpecificationData (torch); annotations only
    from skillweave.specify.tabletop import TabletopSplit

TYPES = USER_TYPES
ITEMS = ITEM_TYPES
# Design seeds (issue 17): data seeds 0-2 (the main model's data set 0 and its streams 1 (CP-SAT) and 2
# (queries); editing screens on data seeds 0 and 1; Table 4's 1200 steps and the query protocol on 0) and
# 1000-1011 (Fig 28's old randomisations 1000-1009; the specification additions chosen on sets A = 1000-1005 and
# B = 1006-1011; the query protocol checked on 1000-1008; docs/specify.md). Evaluation: fresh data seeds.
DESIGN_SEEDS = seed_ranges((0, 3), (1000, 1012))
MAIN_SEED = 20_000  # the main model's data seed (Fig 29-31, Tables 3-5); streams MAIN_SEED + 1, + 2
FIG28_OFFSET = 21_000  # Fig 28's data randomisations 21000, 21001, ... (specification-links uses the same)
EXPECTED_LINKS = {
    "careful": {o: True for o in ITEMS},
    "normal": {o: o == "glass" for o in ITEMS},
    "aggressive": {o: False for o in ITEMS},
}


@dataclass
class StudyConfig:
    """Data sizes, model steps and the causal analysis's settings of the study (§4.7.1 sizes)."""

    n_train_scenes: int = 20  # per user type
    n_test_scenes: int = 20  # per user type, novel items
    n_traj: int = 10  # demonstrations per scene
    model_steps: int = 600
    causal_z_per_scene: int = 32
    causal_permutations: int = 5000
    causal_fits: int = 3  # Table 4's surrogate: mean prediction of this many fits of the main model (seeds differ)
    causal_steps: int = 1200  # ... each trained this many steps (the main model: model_steps); docs/specify.md round 8
    query_per_item: int = 2  # isolating queries per item type and training scene
    seed: int = MAIN_SEED  # the main model's data (and model) seed


#: ``--quick``: fewer test scenes, random paths per scene and permutations (the models are the same)
QUICK_STUDY = {"n_test_scenes": 8, "causal_z_per_scene": 24, "causal_permutations": 2000}


def tabletop_data(seed: int, cfg: StudyConfig) -> tuple[TabletopSplit, TabletopSplit]:
    """Training and novel-item test splits of data randomisation ``seed`` (sizes from ``cfg``); shared,
    so read-only."""
    return _tabletop_data(seed, cfg.n_train_scenes, cfg.n_test_scenes, cfg.n_traj)


@functools.lru_cache(maxsize=12)  # a worker process runs several Fig 28 cells of one data seed (4 s each to make)
def _tabletop_data(seed: int, n_train: int, n_test: int, n_traj: int) -> tuple[TabletopSplit, TabletopSplit]:
    from skillweave.specify.tabletop import make_split

    rng = np.random.default_rng(seed)
    return make_split(rng, n_train, n_traj, "train"), make_split(rng, n_test, n_traj, "novel")


def model_config(seed: int, variant: str, cfg: StudyConfig):
    """The reproduction's SpecificationConfig for ``variant`` ("full" | "ae" | "classifier")."""
    from skillweave.specify.model import SpecificationConfig

    # z_I dropout 0.9: with 20 scenes per type (one demonstration each at k = 1) C otherwise learns
    # scene → label from z_I; per-item colour jitter: the novel items' colours must not decide their type;
    # mirror-averaged predictions; one classifier head per user type, maps pooled also along the curves
    # 0.04 to either side of the path (what lies just beside it), and β = 0.01 (the AE and classifier
    # variants set their own α, β). Each measured in docs/specify.md (library defaults stay as they were)
    return SpecificationConfig(variant=variant, steps=cfg.model_steps, seed=seed, z_dropout=0.9,
                               item_colour_jitter=0.5, mirror_predict=True, classifier_heads="per_type",
                               path_offsets=(0.04,), beta=1e-2)


def fit_surrogate(data, cfg: StudyConfig, first=None):
    """Table 4's surrogate: a :class:`~skillweave.specify.causal.SurrogateEnsemble` of ``cfg.causal_fits``
    fits of the full model on ``data`` (model seeds ``cfg.seed`` + 100 k, ``cfg.causal_steps`` steps each);
    ``first``: the k = 0 fit, if already made with those steps."""
    from dataclasses import replace

    from skillweave.specify.causal import SurrogateEnsemble

    configs = [replace(model_config(cfg.seed + 100 * k, "full", cfg), steps=cfg.causal_steps)
               for k in range(cfg.causal_fits)]
    return SurrogateEnsemble.fit(data, configs, first)


def answer_queries(train: TabletopSplit, cfg: StudyConfig):
    """The simulated users answer isolating queries (``cfg.query_per_item`` per item and scene, stream
    ``cfg.seed + 2``): the extended data and a summary."""
    from skillweave.specify.queries import QueryConfig
    from skillweave.specify.queries import answer_queries as answer

    return answer(train, np.random.default_rng(cfg.seed + 2), QueryConfig(per_item=cfg.query_per_item))
