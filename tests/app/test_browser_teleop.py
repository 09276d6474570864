"""Teleoperation in real headless Chromium: keys move the robot, LfII pushes live, latency and frame rate."""

from __future__ import annotations

import statistics

import pytest

from skillweave.app.server import AppConfig, ServerThread, create_app
from skillweave.data.recorder import load_episodes

from .conftest import hold, key_latencies, open_page, shot, write_latency


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("teleop")
    app = create_app(AppConfig(data_dir=root / "data", traces_dir=root))
    with ServerThread(app) as url:
        yield url, root / "data" / "navigation2d"


@pytest.fixture(scope="module")
def page(browser, server):
    yield from open_page(browser, server[0], "window.sw && window.sw.connected && window.sw.frames > 2")


def state(page) -> dict:
    return page.evaluate("window.sw.lastFrame")


def test_arrow_keys_and_wasd_move_the_robot(page):
    s0 = state(page)["state"]
    hold(page, "ArrowRight", 400)
    page.wait_for_timeout(120)
    s1 = state(page)["state"]
    assert s1["x"] > s0["x"] + 0.3 and s1["y"] == pytest.approx(s0["y"])
    hold(page, "w", 300)
    page.wait_for_timeout(120)
    s2 = state(page)["state"]
    assert s2["y"] > s1["y"] + 0.2 and s2["x"] == pytest.approx(s1["x"])
    assert page.locator("#state").inner_text().startswith(f"x {s2['x']:.2f}")
    page.keyboard.press("Backspace")  # discard this episode: the demonstrations below start clean


def test_latency_and_frame_rate(page, results_dir):
    """Key press → the frame that reflects it on screen (the page's own clock), 20 presses."""
    page.wait_for_timeout(300)
    lat = key_latencies(page, ("ArrowUp", "ArrowDown"), 20, gap_ms=40)
    fps = page.evaluate("window.sw.fps")
    result = write_latency(results_dir, "latency.json", lat, fps, control_hz=20,
                           render_px=page.evaluate("[0, 0].map((_, i) => document.getElementById('frame')"
                                                   "[i ? 'naturalHeight' : 'naturalWidth'])"),
                           browser="Debian chromium, headless",
                           note="key down -> first frame with ack >= key seq painted")
    assert len(lat) == 20
    assert statistics.median(lat) <= 100, result  # target ≤ 100 ms; the tail is the benchmark's
    assert fps >= 15, result  # 20 Hz control rate
    assert page.locator("#fps").inner_text() != "–" and "mean" in page.locator("#latency").inner_text()
    page.keyboard.press("Backspace")


def test_three_demonstrations_with_live_interventions(page, server, results_dir):
    """Two initial demonstrations (no interventions), then LfII: holding right agrees with π → push shown."""
    data = server[1]
    for n, seed in ((1, 1), (2, 6)):  # starts at y = 0.04 and 0.12 (seeded: a reproducible screenshot)
        page.evaluate(f"window.sw.reset({seed})")
        page.wait_for_function("window.sw.lastFrame.steps === 0 && window.sw.lastFrame.state.x === 0")
        hold(page, "ArrowRight", 1300)
        page.keyboard.press("Enter")
        page.wait_for_function(f"window.sw.lastEpisode && window.sw.lastEpisode.n_demos === {n}")
    page.evaluate("window.sw.reset(7)")  # y = 0.39
    page.wait_for_function("window.sw.lastFrame.strategy === 'conditional_lfii' && window.sw.lastFrame.steps === 0")
    page.keyboard.down("ArrowRight")
    page.wait_for_selector("#push-flag", state="visible", timeout=5000)
    shot(page, results_dir, "teleop.png")  # at once: a push lasts k = 10 ticks (0.5 s)
    f = state(page)
    assert f["pushing"] or f["interventions"] >= 1
    page.keyboard.up("ArrowRight")
    assert float(page.locator("#trigger").inner_text()) <= float(page.locator("#threshold").inner_text())
    assert int(page.locator("#interventions").inner_text()) >= 1
    page.keyboard.press("Enter")
    page.wait_for_function("window.sw.lastEpisode.n_demos === 3")
    ep = page.evaluate("window.sw.lastEpisode")
    assert ep["stored"] and ep["pushed"] > 0
    eps = load_episodes(data)  # what the browser recorded is on disk, crash-safe
    assert len(eps) == 3 and [e.metadata["strategy"] for e in eps] == ["none", "none", "conditional_lfii"]
    assert eps[2]["intervened"].sum() == ep["pushed"]


def test_qa_on_the_demonstrations_just_recorded(page):
    """The Q&A page builds its nodes from what this browser recorded (3 demonstrations above)."""
    page.click("button[data-page=qa]")
    page.click("#qa-build")
    page.wait_for_function("window.sw.qa && window.sw.qa.built")
    qa = page.evaluate("window.sw.qa")
    assert qa["n_demos"] == 3 and qa["n_candidates"] == qa["n_nodes"] > 0
    page.keyboard.press("n")
    page.wait_for_function(f"window.sw.qa.n_candidates === {qa['n_candidates'] - 1}")
    page.click("button[data-page=teleop]")


def test_unknown_task_is_an_error_in_the_page(page):
    page.evaluate("window.sw.sendStart('gear-juggling')")
    page.wait_for_selector("#error", state="visible")
    assert "unknown task" in page.locator("#error").inner_text()
    n = page.evaluate("window.sw.frames")
    page.wait_for_function(f"window.sw.frames > {n + 3}")  # frames keep coming: the server kept running
    page.evaluate("window.sw.wsSendRaw('{broken')")
    page.wait_for_function("document.getElementById('error').innerText.includes('malformed JSON')")


def test_gear_assembly_teleop_moves_the_gripper_and_records(page, server, results_dir):
    """The MuJoCo gear task: arrows move the grip site (IK), Space closes the gripper, latency ≤ 100 ms."""
    page.select_option("#task", "gear_assembly")
    page.wait_for_function("window.sw.task === 'gear_assembly' && window.sw.lastFrame.task === 'gear_assembly'",
                           timeout=60_000)
    g0 = state(page)["state"]
    hold(page, "ArrowRight", 500)  # image right = world +y
    page.wait_for_timeout(150)
    g1 = state(page)["state"]
    assert g1["y"] > g0["y"] + 0.02 and abs(g1["x"] - g0["x"]) < 0.01
    hold(page, "e", 300)  # lower
    page.wait_for_timeout(150)
    g2 = state(page)["state"]
    assert g2["z"] < g1["z"] - 0.01
    page.keyboard.press(" ")
    page.wait_for_function("window.sw.lastFrame.state.gripper === 'closed'")
    lat = key_latencies(page, ("ArrowDown", "ArrowUp"), 10, gap_ms=40)
    write_latency(results_dir, "latency_gear.json", lat, page.evaluate("window.sw.fps"), render_px=[96, 96],
                  task="gear_assembly")
    assert statistics.median(lat) <= 100, lat  # the tail is reported by benchmarks/bench_app_latency.py
    shot(page, results_dir, "teleop_gear.png")
    page.keyboard.press("Enter")
    page.wait_for_function("window.sw.lastEpisode.task === 'gear_assembly'")
    ep = page.evaluate("window.sw.lastEpisode")
    assert ep["stored"] and ep["n_demos"] == 1
    eps = load_episodes(server[1].parent / "gear_assembly")
    assert len(eps) == 1 and eps[0]["observation.images.head"].shape[1:] == (96, 96, 3)
    assert len(eps[0]) == ep["steps"] and eps[0]["cartesian_command"][:, 3].max() == 1.0  # the gripper closed
