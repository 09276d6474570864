"""Fixtures of the app tests: real data made with the library, a real server, real headless Chromium."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from skillweave.app.teleop import TeleopStore
from skillweave.compose import Composer, ComposerConfig
from skillweave.core import IdentityEncoder
from skillweave.envs.navigation2d import Navigation2DEnv, NavigationTask
from skillweave.interact.demonstrators import ExpertDemonstrator
from skillweave.interact.interventions import InterventionController, Strategy
from skillweave.interact.lfii import record_demonstration
from skillweave.scoring.oracle import ProgressOracle
from skillweave.tasks.random_walk.env import RandomWalkEnv
from skillweave.tasks.random_walk.library import make_thesis_skills

SCREENSHOTS = Path(__file__).resolve().parents[2] / "docs" / "results" / "app"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def record_expert_demos(data_dir: Path, n: int, seed: int = 0) -> TeleopStore:
    """``n`` noisy-expert demonstrations stored through the app's own store (the teleop page's code path)."""
    store = TeleopStore(data_dir)
    task = NavigationTask()
    env = Navigation2DEnv(task, max_steps=400)
    rng = np.random.default_rng(seed)
    expert = ExpertDemonstrator(task.targets, step=0.1, noise=0.1)
    plain = InterventionController(Strategy.NONE, store.config.lfii.intervention, rng)
    from skillweave.experiments.lfii_navigation import MAPS

    for _ in range(n):
        s = int(rng.integers(2**31))
        demo = record_demonstration(env, expert, store.policy, MAPS, plain, rng, s, 400)
        store.add(demo, {"seed": s, "strategy": "none", "demonstrator": "simulated expert"})
    return store


def write_random_walk_trace(path: Path, seed: int = 1) -> Path:
    """A composed 19-state random walk (Eq. 10 over the five thesis controllers, noisy models)."""
    composer = Composer(make_thesis_skills(19, 0.3), ProgressOracle(1, 20, noise=0.3, rng=np.random.default_rng(seed)),
                        IdentityEncoder(), ComposerConfig(horizon=10, n_samples=1, max_activations=200))
    trace = composer.run(RandomWalkEnv(19), seed=seed)
    trace.to_json(path)
    return path


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    if CHROMIUM is None:
        pytest.skip("Debian's chromium is not installed (make install apt-gets it); browser tests need a real browser")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu"])
        yield b
        b.close()


def shot(page: object, name: str) -> Path:
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    out = SCREENSHOTS / name
    page.screenshot(path=str(out), full_page=True)  # type: ignore[attr-defined]
    return out
