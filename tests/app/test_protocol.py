"""Protocol tests with FastAPI's TestClient: every endpoint, every message type, and the bad inputs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect as ws_connect

from skillweave.app.labelling import LabelConfig, LabelSession
from skillweave.app.protocol import MAX_HTTP_BODY, MAX_WS_MESSAGE
from skillweave.app.server import WS_HARD_LIMIT, AppConfig, ServerThread, create_app, free_port
from skillweave.app.teleop import TeleopSession, TeleopStore
from skillweave.cli import main as cli_main
from skillweave.data.recorder import load_episodes

from .conftest import record_expert_demos, until, write_random_walk_trace

SRC = Path(__file__).resolve().parents[2] / "src"


@pytest.fixture()
def client(tmp_path: Path):
    cfg = AppConfig(data_dir=tmp_path / "data", traces_dir=tmp_path / "traces",
                    label=LabelConfig(scenes_per_type=1, demos_per_scene=6, initial_steps=60, refit_steps=20))
    write_random_walk_trace(tmp_path / "traces" / "rw-trace.json")
    with TestClient(create_app(cfg)) as c:
        yield c


def test_health_index_and_static_assets(client):
    assert client.get("/health").json() == {"status": "ok"}
    page = client.get("/")
    assert page.status_code == 200 and "text/html" in page.headers["content-type"]
    js = client.get("/static/app.js").text
    for text in (page.text, js, client.get("/static/style.css").text):
        assert "http://" not in text and "https://" not in text  # no CDN: everything ships with the package
    tasks = client.get("/api/config").json()["tasks"]
    assert tasks == ["navigation2d", "gear_assembly", "inspection", "inspection_moving"]


def test_teleop_keys_move_the_robot_and_frames_echo_the_key(client):
    with client.websocket_connect("/ws/teleop") as ws:
        ws.send_text(json.dumps({"type": "start", "task": "navigation2d", "seed": 5}))
        until(ws, "started")
        f0 = until(ws, "frame")
        assert f0["image"].startswith("data:image/png;base64,")
        ws.send_text(json.dumps({"type": "keys", "seq": 7, "held": ["right", "up"]}))
        f = until(ws, "frame")
        while f["ack"] < 7:
            f = until(ws, "frame")
        for _ in range(3):
            f = until(ws, "frame")
        assert f["state"]["x"] > f0["state"]["x"] and f["state"]["y"] > f0["state"]["y"]  # NE key: both grow
        assert f["direction"] == pytest.approx([2**-0.5, 2**-0.5])
        ws.send_text(json.dumps({"type": "keys", "seq": 8, "held": []}))
        f = until(ws, "frame")
        while f["ack"] < 8:
            f = until(ws, "frame")
        still = until(ws, "frame")["state"]
        assert until(ws, "frame")["state"] == still  # no key, no push: the robot stays


@pytest.mark.parametrize(
    ("raw", "needle"),
    [
        ("{not json", "malformed JSON"),
        ("x" * (MAX_WS_MESSAGE + 1), "exceeds"),
        (json.dumps({"type": "teleport", "x": 1}), "invalid message"),
        (json.dumps({"type": "keys", "seq": 1, "held": ["sideways"]}), "held"),
        (json.dumps({"type": "keys", "seq": -1, "held": []}), "seq"),
        (json.dumps({"type": "keys", "seq": 1, "held": [], "extra": 1}), "extra"),
        (json.dumps({"type": "start", "task": "gear-juggling"}), "unknown task"),
        (json.dumps({"type": "ping", "t": "NaN"}), "invalid message"),
        ('{"type": "ping", "t": NaN}', "malformed JSON"),
        (json.dumps({"type": "finish"}), "start"),  # before any start
        (json.dumps({"type": "gripper", "closed": "yes"}), "closed"),
    ],
)
def test_teleop_rejects_bad_messages_and_keeps_serving(client, raw, needle):
    with client.websocket_connect("/ws/teleop") as ws:
        ws.send_text(raw)
        err = until(ws, "error")
        assert needle in err["message"]
        ws.send_text(json.dumps({"type": "ping", "t": 1.5}))  # the same connection still works
        assert until(ws, "pong")["t"] == 1.5
    assert client.get("/health").status_code == 200


def test_navigation_has_no_gripper(client):
    with client.websocket_connect("/ws/teleop") as ws:
        ws.send_text(json.dumps({"type": "start", "task": "navigation2d"}))
        ws.send_text(json.dumps({"type": "gripper", "closed": True}))
        assert "no gripper" in until(ws, "error")["message"]


def test_finished_episodes_are_durable_and_reloaded(client, tmp_path):
    with client.websocket_connect("/ws/teleop") as ws:
        ws.send_text(json.dumps({"type": "start", "task": "navigation2d", "seed": 1}))
        until(ws, "started")
        ws.send_text(json.dumps({"type": "keys", "seq": 1, "held": ["right"]}))
        for _ in range(4):
            until(ws, "frame")
        ws.send_text(json.dumps({"type": "finish"}))
        ep = until(ws, "episode")
        assert ep["stored"] and ep["steps"] >= 3 and ep["n_demos"] == 1
    eps = load_episodes(tmp_path / "data" / "navigation2d")
    assert len(eps) == 1 and eps[0]["observation.state"].shape[1] == 3
    assert np.allclose(eps[0]["demo_action"][0], [0.1, 0.0])
    # a new server on the same folder (the old one killed) starts from the stored demonstration
    assert len(TeleopStore(tmp_path / "data" / "navigation2d").demos) == 1


def test_lfii_intervenes_live_once_pi_is_learned(tmp_path):
    """Two initial demonstrations heading right teach π; in the third, holding right agrees with π, so Δπ
    falls to ≤ e_r over the window and the robot pushes sideways (orthogonal to π)."""
    store = TeleopStore(tmp_path)
    s = TeleopSession(store, seed=0)
    for _ in range(store.config.lfii.n_initial):
        s.set_keys(["right"], 1)
        for _ in range(30):
            s.step()
        assert s.frame()["strategy"] == "none"
        s.finish()
    assert store.lfii_ready and len(store.nodes) > 0
    s.set_keys(["right"], 2)
    frames = []
    for _ in range(40):
        s.step()
        frames.append(s.frame())
    assert frames[-1]["strategy"] == "conditional_lfii"
    pushed = [f for f in frames if f["pushing"]]
    assert pushed, "the robot never intervened"
    first = frames.index(pushed[0])
    # the pushed frame shows the Δπ that triggered the push (the window that was just judged)
    assert frames[first]["alignment"] is not None and frames[first]["alignment"] <= frames[0]["threshold"]
    assert frames[first - 1]["alignment"] is None  # the window (k = 10 steps) was still filling
    push = np.array(pushed[0]["push"])
    assert abs(push[1]) > abs(push[0])  # sideways to the learned rightward π
    info = s.finish()
    assert info["pushed"] == len(pushed)


def test_qa_build_answer_and_bad_input(client, tmp_path):
    r = client.post("/api/qa/build")
    assert r.status_code == 400 and "no recorded" in r.json()["error"]
    record_expert_demos(tmp_path / "data" / "navigation2d", 3)
    st = client.post("/api/qa/build").json()
    assert st["n_nodes"] == st["n_candidates"] > 10 and st["question"] is not None
    radii = [st["nodes"][i]["radius"] for i in st["order"]]
    assert radii == sorted(radii)  # smallest volume first
    q = st["question"]["node"]
    assert st["nodes"][q]["radius"] == radii[0] and len(st["question"]["samples"]) == 20
    after = client.post("/api/qa/answer", json={"node": q, "salient": False}).json()
    assert after["n_candidates"] == st["n_candidates"] - 1
    assert all(q not in e for e in after["edges"])
    assert after["question"]["node"] != q
    assert client.post("/api/qa/answer", json={"node": 10**4, "salient": True}).status_code == 400
    assert client.post("/api/qa/answer", json={"node": 1}).status_code == 422
    assert client.post("/api/qa/answer", content=b"{nope", headers={"content-type": "application/json"}
                       ).status_code == 400
    big = client.post("/api/qa/answer", content=b" " * (MAX_HTTP_BODY + 1))
    assert big.status_code == 413 and "exceeds" in big.json()["error"]
    # answers are saved: a rebuilt session on the same recordings keeps them
    assert client.post("/api/qa/build").json()["n_answered"] == 1


def test_labels_refit_the_model_and_bad_input(client):
    st = client.get("/api/label").json()
    client.app.state.labels.wait(60)
    st = client.get("/api/label").json()
    assert st["ready"] and st["query"]["kind"].startswith("isolating")
    bad = client.post("/api/label/settings", json={"user_type": "reckless"})
    assert bad.status_code == 400 and "unknown user type" in bad.json()["error"]
    assert client.post("/api/label/settings", json={"scene": 999}).status_code == 400
    assert client.post("/api/label/answer", json={"query_id": 10**6, "valid": True}).status_code == 400
    new = client.post("/api/label/answer", json={"query_id": st["query"]["id"], "valid": False}).json()
    assert new["n_labels"] == 1 and new["n_examples"] == st["n_examples"] + 1
    assert not np.allclose(new["map"], st["map"])  # the refit model's validity map moved
    assert new["query"]["id"] != st["query"]["id"]
    assert client.post("/api/label/draw", json={"z": [0.5, 1.5]}).status_code == 422
    assert client.post("/api/label/draw", json={"z": [0.5]}).status_code == 422
    drawn = client.post("/api/label/draw", json={"z": [0.2, 0.8]}).json()["query"]
    assert drawn["kind"] == "your path" and drawn["z"] == [0.2, 0.8]
    assert drawn["path"][0] == [0.08, 0.08] and drawn["path"][-1] == [0.92, 0.92]  # start to goal
    # labels are on disk before the refit; a restarted server replays them onto the same scenes
    again = LabelSession(client.app.state.labels.data_dir, client.app.state.labels.cfg)
    again.start()
    assert again.wait(60) and again.n_labels == 1
    assert again.state()["n_examples"] == new["n_examples"]


def test_trace_endpoints_validate_names_and_content(client, tmp_path):
    names = client.get("/api/traces").json()["traces"]
    assert names == ["rw-trace.json"]
    v = client.get("/api/trace", params={"name": "rw-trace.json"}).json()
    assert v["success"] and len(v["decisions"]) >= 3 and set(v["decisions"][0]["scores"]) == set(v["skills"])
    r = client.get("/api/trace", params={"name": "../../etc/passwd"})
    assert r.status_code == 404 and "unknown trace" in r.json()["error"]
    raw = json.loads((tmp_path / "traces" / "rw-trace.json").read_text())
    assert client.post("/api/trace", json=raw).json()["n_activations"] == v["n_activations"]
    raw["decisions"][0]["chosen"] = "teleport_b1.0"
    bad = client.post("/api/trace", json=raw)
    assert bad.status_code == 422 and "unknown skill" in bad.json()["error"]
    assert client.post("/api/trace", content=b"[1, 2").status_code == 400
    assert client.post("/api/trace", json={"skills": []}).status_code == 422


def test_cli_serve_answers_health_and_warns_off_localhost(tmp_path):
    assert cli_main(["serve", "--task", "nope", "--data", str(tmp_path)]) == 2
    port = free_port()
    env = {**os.environ, "PYTHONPATH": str(SRC), "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "skillweave.cli", "serve", "--port", str(port), "--host", "0.0.0.0",
                             "--data", str(tmp_path / "d"), "--traces", str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, text=True)
    try:
        t0 = time.monotonic()
        while True:
            try:
                r = httpx.get(f"http://127.0.0.1:{port}/health", timeout=1)
                break
            except httpx.TransportError:
                assert proc.poll() is None and time.monotonic() - t0 < 60, "server did not come up"
                time.sleep(0.2)
        assert r.status_code == 200 and r.json() == {"status": "ok"}
        # record one episode over a real websocket, then kill the server hard: the episode must survive
        with ws_connect(f"ws://127.0.0.1:{port}/ws/teleop") as ws:
            ws.send(json.dumps({"type": "start", "task": "navigation2d", "seed": 2}))
            ws.send(json.dumps({"type": "keys", "seq": 1, "held": ["down"]}))
            for _ in range(6):
                ws.recv()
            ws.send(json.dumps({"type": "finish"}))
            while (m := json.loads(ws.recv()))["type"] != "episode":
                pass
            ws.send(json.dumps({"type": "keys", "seq": 2, "held": ["up"]}))  # a second, unfinished episode
            ws.recv()
        proc.kill()
        out = proc.communicate(timeout=20)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=20)
    assert "warning" in out and "0.0.0.0" in out
    eps = load_episodes(tmp_path / "d" / "navigation2d")
    assert len(eps) == 1 and len(eps[0]) == m["steps"] and eps[0]["demo_action"][0][1] < 0


def test_real_server_closes_on_oversized_websocket_frames(tmp_path):
    """Below the hard limit the handler answers with an error; above it uvicorn closes the socket (1009)."""
    app = create_app(AppConfig(data_dir=tmp_path / "data", traces_dir=tmp_path))
    with ServerThread(app) as url, ws_connect(url.replace("http", "ws") + "/ws/teleop") as ws:
        ws.send("y" * (MAX_WS_MESSAGE + 10))
        assert "exceeds" in json.loads(ws.recv())["message"]
        ws.send("z" * (WS_HARD_LIMIT + 1))
        with pytest.raises(ConnectionClosed) as e:
            ws.recv(timeout=5)
        assert e.value.rcvd is not None and e.value.rcvd.code == 1009
        assert httpx.get(url + "/health").json() == {"status": "ok"}  # the server itself is fine


def test_other_sites_cannot_drive_the_robot_or_post(client):
    """Cross-site websocket hijacking and cross-site POSTs are refused; the page's own origin is accepted."""
    evil = {"origin": "http://evil.example"}
    with pytest.raises(WebSocketDisconnect) as e, client.websocket_connect("/ws/teleop", headers=evil) as ws:
        ws.receive_json()
    assert e.value.code == 1008
    r = client.post("/api/qa/answer", json={"node": 0, "salient": True}, headers=evil)
    assert r.status_code == 403
    own = {"origin": "http://testserver"}
    with client.websocket_connect("/ws/teleop", headers=own) as ws:
        ws.send_text(json.dumps({"type": "ping", "t": 2.0}))
        assert until(ws, "pong")["t"] == 2.0
    assert client.post("/api/qa/answer", json={"node": 0, "salient": True}, headers=own).status_code == 400  # no nodes
