"""The Q&A, labelling and composition pages in real headless Chromium."""

from __future__ import annotations

import json

import pytest

from skillweave.app.labelling import LabelConfig
from skillweave.app.server import AppConfig, ServerThread, create_app

from .conftest import open_page, record_expert_demos, shot, write_random_walk_trace


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("pages")
    record_expert_demos(root / "data" / "navigation2d", 3)  # a recorded set, through the app's own store
    write_random_walk_trace(root / "traces" / "random-walk" / "rw-trace.json")
    cfg = AppConfig(data_dir=root / "data", traces_dir=root / "traces",
                    label=LabelConfig(scenes_per_type=2, demos_per_scene=6, initial_steps=120, refit_steps=20))
    app = create_app(cfg)
    app.state.labels.start()  # fit while the Q&A test runs
    with ServerThread(app) as url:
        yield url, root


@pytest.fixture(scope="module")
def page(browser, server):
    yield from open_page(browser, server[0], "window.sw && window.sw.connected", height=800)


def canvas_pixels(page, cid: str) -> list[int]:
    return page.evaluate(f"Array.from(document.getElementById('{cid}').getContext('2d')"
                         f".getImageData(0, 0, 400, 400).data.filter((_, i) => i % 4 === 0 && i % 64 === 0))")


def test_qa_answers_shrink_the_graph(page, results_dir):
    page.click("button[data-page=qa]")
    page.click("#qa-build")
    page.wait_for_function("window.sw.qa && window.sw.qa.built")
    qa = page.evaluate("window.sw.qa")
    n0, e0 = qa["n_candidates"], len(qa["edges"])
    assert n0 == qa["n_nodes"] > 10 and int(page.locator("#qa-candidates").inner_text()) == n0
    first = qa["question"]["node"]
    assert qa["nodes"][first]["radius"] == min(n["radius"] for n in qa["nodes"])  # smallest volume first
    page.click("#qa-yes")  # the tightest node: where every demonstration agrees
    page.wait_for_function("window.sw.qa.n_answered === 1")
    for i in range(3):
        page.keyboard.press("n")
        page.wait_for_function(f"window.sw.qa.n_answered === {i + 2}")
    qa = page.evaluate("window.sw.qa")
    assert qa["n_candidates"] == n0 - 3
    assert int(page.locator("#qa-candidates").inner_text()) == n0 - 3
    assert len(qa["edges"]) < e0 and page.locator("#qa-edges").inner_text() == str(len(qa["edges"]))
    assert qa["nodes"][first]["answer"] is True and qa["nodes"][first]["candidate"]
    shot(page, results_dir, "qa.png")


def test_labels_change_the_models_validity_map(page, results_dir):
    page.click("button[data-page=label]")
    painted = "window.sw.labelPainted === window.sw.labelDraws"
    page.wait_for_function(f"window.sw.label && window.sw.label.ready && {painted}", timeout=60_000)
    page.select_option("#label-type", "careful")
    page.wait_for_function("window.sw.label.user_type === 'careful' && " + painted)
    before = page.evaluate("window.sw.label")
    px0 = canvas_pixels(page, "label-canvas")
    assert before["query"]["kind"].startswith("isolating")  # isolating queries come first
    page.click("#label-invalid")
    page.wait_for_function("window.sw.label.n_labels === 1 && " + painted)
    after = page.evaluate("window.sw.label")
    assert after["n_examples"] == before["n_examples"] + 1
    diff = max(abs(a - b) for ra, rb in zip(after["map"], before["map"]) for a, b in zip(ra, rb))
    assert diff > 1e-3, "the refit did not move the validity map"
    assert canvas_pixels(page, "label-canvas") != px0  # and the page redrew it
    assert after["fit_seconds"] < 10  # a refit takes seconds at most
    page.click("#label-canvas", position={"x": 80, "y": 60})  # draw a path bending through the top-left
    page.wait_for_function("window.sw.label.query.kind === 'your path' && " + painted)
    z = page.evaluate("window.sw.label.query.z")
    assert z[0] == pytest.approx(0.2, abs=0.01) and z[1] == pytest.approx(0.85, abs=0.01)
    for n in range(2, 11):  # ten labels in all, as a person would give them
        page.keyboard.press("v" if n % 2 else "i")
        page.wait_for_function(f"window.sw.label.n_labels === {n}")
    page.wait_for_function(painted)
    assert page.locator("#label-count").inner_text() == "10"
    shot(page, results_dir, "label.png")
    page.evaluate("window.sw.labelSettings({user_type: 'reckless'})")
    page.wait_for_selector("#error", state="visible")
    assert "unknown user type" in page.locator("#error").inner_text()


def test_scrub_a_composition_trace(page, server, results_dir):
    page.click("button[data-page=compose]")
    page.wait_for_function("document.querySelectorAll('#trace-select option').length > 1")
    page.select_option("#trace-select", "random-walk/rw-trace.json")
    page.wait_for_function("window.sw.trace !== null")
    tr = page.evaluate("window.sw.trace")
    n = len(tr["decisions"])
    assert n >= 3 and page.locator("#trace-count").inner_text() == str(n)
    seen = []
    for i in range(n):
        page.locator("#trace-slider").fill(str(i))
        page.wait_for_function(f"window.sw.traceIndex === {i}")
        seen.append(page.locator("#trace-chosen").inner_text())
    assert seen == [d["chosen"] for d in tr["decisions"]]
    page.locator("#trace-slider").fill("1")
    info = page.locator("#trace-info").inner_text()
    assert f"chosen {tr['decisions'][1]['chosen']}" in info and "faults in this run" in info
    shot(page, results_dir, "compose.png")
    # a file with a skill name the trace does not declare: an error in the page, not a crash
    raw = json.loads((server[1] / "traces" / "random-walk" / "rw-trace.json").read_text())
    raw["decisions"][0]["scores"]["warp_drive"] = 1.0
    page.set_input_files("#trace-file", files=[{"name": "bad.json", "mimeType": "application/json",
                                                 "buffer": json.dumps(raw).encode()}])
    page.wait_for_selector("#error", state="visible")
    assert "unknown skill" in page.locator("#error").inner_text()
    page.evaluate("window.sw.traceOpen('../../secret.json')")
    page.wait_for_function("document.getElementById('error').innerText.includes('unknown trace')")
