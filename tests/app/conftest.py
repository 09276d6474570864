"""Fixtures of the app tests: real data made with the library, a real server, real headless Chromium."""

from __future__ import annotations

import json
import os
import shutil
import statistics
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

# The browser tests write their screenshots and latency files to a temporary folder; naming a folder here
# (`SKILLWEAVE_APP_RESULTS=docs/results/app python -m pytest tests/app -k browser`) refreshes the committed ones.
RESULTS_ENV = "SKILLWEAVE_APP_RESULTS"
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


@pytest.fixture(scope="session")
def results_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Where screenshots and latency files go: ``$SKILLWEAVE_APP_RESULTS`` if set, else a temporary folder."""
    named = os.environ.get(RESULTS_ENV)
    out = Path(named) if named else tmp_path_factory.mktemp("app-results")
    out.mkdir(parents=True, exist_ok=True)
    return out


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    if CHROMIUM is None:
        pytest.skip("Debian's chromium is not installed (make install apt-gets it); browser tests need a real browser")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu"])
        yield b
        b.close()


def open_page(browser: object, url: str, ready: str, height: int = 760, timeout_ms: int = 30_000) -> Iterator[object]:
    """A fresh browser context on the app at ``url``, yielded once the JS condition ``ready`` holds."""
    ctx = browser.new_context(viewport={"width": 1000, "height": height})  # type: ignore[attr-defined]
    p = ctx.new_page()
    p.goto(url + "/")
    p.wait_for_function(ready, timeout=timeout_ms)
    yield p
    ctx.close()


def shot(page: object, out_dir: Path, name: str) -> Path:
    out = out_dir / name
    page.screenshot(path=str(out), full_page=True)  # type: ignore[attr-defined]
    return out


def hold(page: object, key: str, ms: int) -> None:
    page.keyboard.down(key)  # type: ignore[attr-defined]
    page.wait_for_timeout(ms)  # type: ignore[attr-defined]
    page.keyboard.up(key)  # type: ignore[attr-defined]


def key_latencies(page: object, keys: tuple[str, str], presses: int, gap_ms: int) -> list[float]:
    """Press the two keys in turn; each press's key → painted-frame latency in ms (the page's own clock)."""
    before = page.evaluate("window.sw.latencies.length")  # type: ignore[attr-defined]
    for i in range(presses):
        key = keys[i % 2]
        page.keyboard.down(key)  # type: ignore[attr-defined]
        page.wait_for_function(f"window.sw.latencies.length > {before + i}")  # type: ignore[attr-defined]
        page.keyboard.up(key)  # type: ignore[attr-defined]
        page.wait_for_timeout(gap_ms)  # type: ignore[attr-defined]
    return page.evaluate(f"window.sw.latencies.slice({before})")  # type: ignore[attr-defined]


def write_latency(out_dir: Path, name: str, lat: list[float], fps: float, **extra: object) -> dict[str, object]:
    """The latency summary written beside the screenshots; returned for the assertion messages."""
    result = {"presses": len(lat), "latency_ms_mean": statistics.mean(lat), "latency_ms_median": statistics.median(lat),
              "latency_ms_max": max(lat), "frame_rate_hz": fps, **extra}
    (out_dir / name).write_text(json.dumps(result, indent=1))
    return result


def until(ws: object, kind: str, limit: int = 400) -> dict:
    """The next websocket message of type ``kind`` (skipping others, at most ``limit``)."""
    for _ in range(limit):
        m = ws.receive_json()  # type: ignore[attr-defined]
        if m["type"] == kind:
            return m
    raise AssertionError(f"no {kind!r} message in {limit}")
