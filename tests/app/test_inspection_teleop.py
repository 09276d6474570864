"""The inspection task on the teleoperation websocket (ASGI, FastAPI's TestClient) and its keyboard session."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from skillweave.app.inspection_teleop import INSPECTION_TASKS, InspectionTeleopSession
from skillweave.app.server import AppConfig, create_app
from skillweave.data.recorder import load_episodes
from skillweave.tasks.inspection import KEY_NAMES, SimulatedInspectionKeys

from .conftest import until

# key index of SimulatedInspectionKeys -> the browser's held keys that make it
HELD = {0: ["right"], 1: ["right", "up"], 2: ["up"], 3: ["up", "left"], 4: ["left"], 5: ["left", "down"],
        6: ["down"], 7: ["down", "right"], 8: ["lower"], 9: ["raise"]}


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("app")
    with TestClient(create_app(AppConfig(data_dir=tmp / "data", traces_dir=tmp / "traces"))) as c:
        c.data_dir = tmp / "data"
        yield c


def acked(ws, seq: int, extra: int = 0) -> dict:
    """The first frame that has seen key message ``seq``, then ``extra`` frames more."""
    f = until(ws, "frame")
    while f["ack"] < seq:
        f = until(ws, "frame")
    for _ in range(extra):
        f = until(ws, "frame")
    return f


def test_keys_move_the_camera_in_the_image_frame_and_episodes_are_stored(client):
    assert set(INSPECTION_TASKS) <= set(client.get("/api/config").json()["tasks"])
    with client.websocket_connect("/ws/teleop") as ws:
        ws.send_text(json.dumps({"type": "start", "task": "inspection", "seed": 3}))
        until(ws, "started")
        f0 = until(ws, "frame")
        assert f0["task"] == "inspection" and f0["image"].startswith("data:image/png;base64,")
        assert f0["state"]["n_visited"] == 0 and f0["state"]["next_part"] == "red base"
        ws.send_text(json.dumps({"type": "keys", "seq": 1, "held": ["up"]}))  # image up = world +x
        f = acked(ws, 1, extra=6)
        assert f["direction"] == pytest.approx([1.0, 0.0, 0.0])
        assert f["state"]["x"] > f0["state"]["x"] + 0.03 and abs(f["state"]["y"] - f0["state"]["y"]) < 0.005
        ws.send_text(json.dumps({"type": "keys", "seq": 2, "held": ["lower", "left"]}))  # vertical wins
        g = acked(ws, 2, extra=6)
        assert g["state"]["z"] < f["state"]["z"] - 0.03 and abs(g["state"]["y"] - f["state"]["y"]) < 0.005
        ws.send_text(json.dumps({"type": "keys", "seq": 3, "held": []}))
        still = acked(ws, 3, extra=2)
        assert until(ws, "frame")["state"] == still["state"] and still["direction"] is None  # static: nothing moves
        ws.send_text(json.dumps({"type": "gripper", "closed": True}))
        assert "no gripper" in until(ws, "error")["message"]
        ws.send_text(json.dumps({"type": "finish"}))
        ep = until(ws, "episode")
        assert ep["stored"] and ep["task"] == "inspection" and ep["n_demos"] == 1
    eps = load_episodes(client.data_dir / "inspection")
    assert len(eps) == 1 and len(eps[0]) == ep["steps"] == still["steps"]
    assert eps[0]["observation.images.wrist"].shape[1:] == (64, 64, 3)
    np.testing.assert_allclose(np.linalg.norm(eps[0]["action"], axis=1), 0.02, rtol=1e-5)
    assert set(eps[0]["key"].tolist()) == {KEY_NAMES.index("up"), KEY_NAMES.index("lower")}


def test_moving_parts_keep_moving_after_the_first_press(client):
    with client.websocket_connect("/ws/teleop") as ws:
        ws.send_text(json.dumps({"type": "start", "task": "inspection_moving", "seed": 1}))
        until(ws, "started")
        idle = [until(ws, "frame") for _ in range(4)]
        assert idle[-1]["steps"] == 0  # the world waits for the person's first key
        ws.send_text(json.dumps({"type": "keys", "seq": 1, "held": ["right"]}))
        ws.send_text(json.dumps({"type": "keys", "seq": 2, "held": []}))
        f = acked(ws, 2)
        later = acked(ws, 2, extra=8)
        assert later["steps"] > f["steps"] and later["image"] != f["image"]  # parts move, camera stays
        assert later["state"]["y"] == pytest.approx(f["state"]["y"], abs=1e-3)


def test_a_person_at_the_keyboard_completes_the_inspection(tmp_path: Path):
    """The session driven tick by tick with the keys a person would hold (the simulated key source's choice)."""
    session = InspectionTeleopSession(tmp_path / "inspection", "inspection", seed=2)
    chooser, rng = SimulatedInspectionKeys(), np.random.default_rng(0)
    for tick in range(2 * session.env.config.max_steps):
        session.set_keys(HELD[chooser.key(session.obs, rng)], tick)
        session.step()
        if session.done:
            break
    assert session.success and session.frame()["state"]["next_part"] is None
    info = session.finish()
    session.close()
    assert info["stored"] and info["success"]
    (ep,) = load_episodes(tmp_path / "inspection")
    assert ep.metadata["success"] and ep["observation.state"][-1, 3] == 3  # visited count before the last step
