import os

os.environ.setdefault("MUJOCO_GL", "egl")
# One BLAS/OpenMP thread per process, set before NumPy or torch load: make test runs one worker per core, and
# OpenBLAS's default (one busy-waiting thread per core) would have every worker spin on the other's core.
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import pytest
from hypothesis import settings

# make test draws the same examples on every run and machine (a red CI run can be rerun and debugged);
# HYPOTHESIS_PROFILE=explore draws fresh ones for a longer search.
settings.register_profile("default", derandomize=True)
settings.register_profile("explore", derandomize=False, max_examples=200)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

# The files that take longest (CPU seconds on the 2-core machine, docs/performance.md), longest first. pytest-xdist
# hands whole files to the workers in collection order, so starting with these keeps one long file from running
# alone at the end. Only the order of files changes; tests inside a file keep theirs.
LONGEST_FIRST = (
    "experiments/test_specification_aware_experiment.py",
    "experiments/test_discrete_skills.py",
    "specify/test_experiment.py",
    "experiments/test_gear_determinism.py",
    "interact/test_lfii.py",
    "specify/test_model.py",
    "app/test_browser_pages.py",
    "experiments/test_sequence_planning_experiment.py",
    "dynamics/test_outcome.py",
    "specify/test_rules.py",
    "experiments/test_lfii_inspection_experiment.py",
    "compose/test_lookahead.py",
    "experiments/test_learned_composition.py",
    "experiments/test_skill_discovery_experiment.py",
)
_TESTS = os.path.dirname(os.path.abspath(__file__))


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    rank = {os.path.join(_TESTS, f): i for i, f in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(str(item.path), len(rank)))  # stable: the rest keep their order


@pytest.fixture(scope="session")
def sweep_cells() -> list[dict]:
    """Four composed random-walk cells (30 states, noise 0 / 0.3 on dynamics and goal, seeds 1-3): the sweep
    runner's backends must give them identical results (tests/test_sweep.py, tests/test_sweep_ray_bind.py)."""
    from skillweave.experiments.random_walk import make_config

    cfg = make_config(quick=True)
    grid = [(p, q) for p in (0.0, 0.3) for q in (0.0, 0.3)]
    return [dict(n_states=30, dyn_noise=p, goal_noise=q, seeds=[1, 2, 3], cfg=cfg) for p, q in grid]


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int:
    """``-n auto``: one worker per core this process may use, at most 4 (each worker imports torch, MuJoCo and
    the rest once; beyond 4 the longest file, not the number of workers, sets the wall time)."""
    return max(1, min(4, len(os.sched_getaffinity(0))))
