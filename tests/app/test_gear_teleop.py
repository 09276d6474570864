"""The gear assembly's teleop session driven tick by tick (no browser): IK steps, the gripper, the stored episode."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skillweave.app.gear_teleop import COMMAND, GearTeleopSession
from skillweave.data.recorder import load_episodes


def test_keys_move_the_grip_site_and_the_episode_is_stored(tmp_path: Path):
    session = GearTeleopSession(tmp_path / "gear_assembly", seed=0, max_steps=200)
    f0 = session.frame()
    assert f0["task"] == "gear_assembly" and f0["image"].startswith("data:image/png;base64,")
    assert f0["direction"] is None and f0["state"]["gripper"] == "open" and not f0["lfii_on"]
    assert not session.step()  # nothing held: the arm does not move and nothing is recorded
    session.set_keys(["right"], 1)  # image right = world +y
    for _ in range(20):
        assert session.step()
    f1 = session.frame()
    assert f1["ack"] == 1 and f1["seq"] == f0["seq"] + 1 and f1["direction"] == [0.0, 0.005, 0.0]
    assert f1["state"]["y"] > f0["state"]["y"] + 0.03 and abs(f1["state"]["x"] - f0["state"]["x"]) < 0.01
    session.set_keys([], 2)
    session.set_gripper(True, 3)
    assert session.step() and not session.step()  # the changed gripper command steps once, then the arm holds
    assert session.frame()["state"]["gripper"] == "closed" and session.key_seq == 3
    info = session.finish()
    assert info["stored"] and info["steps"] == 21 and session.n_demos == 1 and session.steps == 0
    assert not session.finish()["stored"]  # an empty episode is not stored
    session.close()
    (ep,) = load_episodes(tmp_path / "gear_assembly")
    assert len(ep) == 21 and ep.metadata["task"] == "gear_assembly" and ep.metadata["strategy"] == "none"
    assert ep["observation.images.head"].shape == (21, 96, 96, 3)
    np.testing.assert_allclose(ep[COMMAND][:20, :3], np.tile([0.0, 0.005, 0.0], (20, 1)), atol=1e-7)
    assert ep[COMMAND][-1, 3] == 1.0 and (ep[COMMAND][:20, 3] == -1.0).all()
    # a new session over the same folder counts what is already there
    again = GearTeleopSession(tmp_path / "gear_assembly", seed=1, max_steps=200)
    assert again.n_demos == 1 and again.frame()["n_demos"] == 1
    again.close()
