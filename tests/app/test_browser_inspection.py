"""The inspection task in real headless Chromium: a person drives the wrist camera with the keyboard."""

from __future__ import annotations

import statistics

import pytest

from skillweave.app.server import AppConfig, ServerThread, create_app
from skillweave.data.recorder import load_episodes

from .conftest import hold, key_latencies, open_page, shot, write_latency


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("inspection")
    with ServerThread(create_app(AppConfig(data_dir=root / "data", traces_dir=root, task="inspection"))) as url:
        yield url, root / "data"


@pytest.fixture(scope="module")
def page(browser, server):
    yield from open_page(browser, server[0], "window.sw && window.sw.connected && window.sw.lastFrame && "
                         "window.sw.lastFrame.task === 'inspection'", timeout_ms=60_000)


def state(page) -> dict:
    return page.evaluate("window.sw.lastFrame")["state"]


def test_keyboard_moves_the_camera_and_the_episode_is_stored(page, server, results_dir):
    s0 = state(page)
    assert "next: red base" in page.locator("#state").inner_text()
    assert page.locator(".lfii-only").first.is_hidden()
    hold(page, "ArrowUp", 500)  # wrist image up = world +x
    page.wait_for_timeout(200)
    s1 = state(page)
    assert s1["x"] > s0["x"] + 0.02 and abs(s1["y"] - s0["y"]) < 0.005
    hold(page, "e", 400)  # lower
    page.wait_for_timeout(200)
    s2 = state(page)
    assert s2["z"] < s1["z"] - 0.02
    lat = key_latencies(page, ("ArrowRight", "ArrowLeft"), 10, gap_ms=60)
    write_latency(results_dir, "latency_inspection.json", lat, page.evaluate("window.sw.fps"), render_px=[160, 320],
                  task="inspection")
    assert statistics.median(lat) <= 150, lat
    shot(page, results_dir, "teleop_inspection.png")
    page.keyboard.press("Enter")
    page.wait_for_function("window.sw.lastEpisode && window.sw.lastEpisode.task === 'inspection'")
    ep = page.evaluate("window.sw.lastEpisode")
    assert ep["stored"] and ep["n_demos"] == 1
    (stored,) = load_episodes(server[1] / "inspection")
    assert len(stored) == ep["steps"] and stored["observation.images.wrist"].shape[1:] == (64, 64, 3)
