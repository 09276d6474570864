"""The camera-observed inspection task: spaces, determinism, the IK, the images, the expert and Table 10's metric."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from skillweave.core.validation import InvalidInputError
from skillweave.tasks.inspection import (
    ENV_ID,
    KEY_DIRECTIONS,
    N_PARTS,
    PART_RGBA,
    InspectionConfig,
    InspectionEnv,
    InspectionExpert,
    KeyboardInspection,
    SimulatedInspectionKeys,
    min_part_distances,
)
from skillweave.tasks.inspection.env import TABLE_Z

LAYOUT = np.array([[-0.2, -0.15], [-0.15, 0.15], [0.05, 0.15], [0.05, -0.12]])


@pytest.fixture(scope="module")
def env():
    e = InspectionEnv()
    yield e
    e.close()


@pytest.fixture(scope="module")
def moving():
    e = InspectionEnv(moving=True)
    yield e
    e.close()


def _run_expert(env: InspectionEnv, seed: int) -> tuple[dict, list[int], np.ndarray, np.ndarray]:
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    expert = InspectionExpert()
    visits, eef, parts = [0], [obs["eef_pos"]], [obs["parts"]]
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(expert.act(obs, rng))
        done = term or trunc
        visits.append(int(obs["n_visited"][0]))
        eef.append(obs["eef_pos"])
        parts.append(obs["parts"])
    return info, visits, np.array(eef), np.array(parts)


def test_registered_spaces_and_observation_types():
    e = gym.make(ENV_ID, image_size=32, max_steps=5)
    obs, info = e.reset(seed=0)
    space = e.observation_space
    assert set(space.spaces) == {"image", "eef_pos", "n_visited", "parts"}
    assert space["image"].shape == (32, 32, 3) and obs["image"].dtype == np.uint8
    assert obs["eef_pos"].shape == (3,) and obs["eef_pos"].dtype == np.float64
    assert obs["parts"].shape == (N_PARTS, 3) and obs["n_visited"].shape == (1,)
    assert e.action_space.shape == (3,)
    assert space.contains(obs)
    assert set(info) >= {"success", "parts", "n_visited"}
    for _ in range(5):
        obs, _, term, trunc, _ = e.step(np.zeros(3))
    assert trunc and not term
    e.close()
    with pytest.raises(InvalidInputError, match="image_size"):
        InspectionConfig(image_size=8)
    with pytest.raises(InvalidInputError, match="unknown InspectionConfig"):
        InspectionEnv(speed=1)


def test_gymnasium_s_env_checker_passes(moving):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # its warnings (unbounded boxes, dtype mismatches...) fail the test
        check_env(moving, skip_render_check=True)


def test_reset_is_deterministic_and_seeds_differ(env):
    a, _ = env.reset(seed=7)
    b, _ = env.reset(seed=7)
    c, _ = env.reset(seed=8)
    np.testing.assert_array_equal(a["image"], b["image"])
    np.testing.assert_array_equal(a["parts"], b["parts"])
    assert not np.allclose(a["parts"], c["parts"])
    d = np.linalg.norm(a["parts"][:, None, :2] - a["parts"][None, :, :2], axis=-1) + np.eye(N_PARTS)
    assert d.min() >= InspectionConfig().min_separation


def test_actions_are_clipped_and_the_ik_tracks_the_displacement(env):
    obs, _ = env.reset(seed=1)
    p0 = obs["eef_pos"]
    r0 = env.data.site_xmat[env.site].reshape(3, 3).copy()
    obs, *_ = env.step(np.array([0.05, 0.0, 0.0]))  # 5 cm asked, max_step = 2 cm
    np.testing.assert_allclose(env.target - p0, [0.02, 0.0, 0.0], atol=1e-3)
    moved = obs["eef_pos"] - p0
    assert 0.01 < moved[0] < 0.021 and np.abs(moved[1:]).max() < 4e-3  # the servos lag behind within a step
    for _ in range(3):
        obs, *_ = env.step(np.zeros(3))
    np.testing.assert_allclose(obs["eef_pos"] - p0, [0.02, 0.0, 0.0], atol=1e-3)
    for a in ([0.0, -0.015, 0.0], [0.0, 0.0, -0.015], [0.01, 0.01, 0.01]):
        p = obs["eef_pos"]
        for _ in range(3):
            obs, *_ = env.step(np.array(a) / 3)
        for _ in range(3):
            obs, *_ = env.step(np.zeros(3))
        np.testing.assert_allclose(obs["eef_pos"] - p, a, atol=1.5e-3)
    # the camera keeps looking straight down
    r1 = env.data.site_xmat[env.site].reshape(3, 3)
    assert np.arccos(np.clip(r0[:, 2] @ r1[:, 2], -1, 1)) < 0.01
    with pytest.raises(InvalidInputError, match="3 finite"):
        env.step(np.array([0.0, np.nan, 0.0]))


def _hue_class(pixels: np.ndarray) -> np.ndarray:
    """Per pixel (N, 3) uint8: the index of the part whose colour has the nearest hue, or 4 for unsaturated
    (table) pixels."""
    rgb = np.vstack([pixels, (PART_RGBA[:, :3] * 255).astype(np.uint8)]).astype(float) / 255
    mx, mn = rgb.max(1), rgb.min(1)
    sat = (mx - mn) / np.maximum(mx, 1e-9)
    hue = np.angle(rgb @ np.array([1.0, np.exp(2j * np.pi / 3), np.exp(4j * np.pi / 3)]))  # hue as an angle
    px, ref = hue[: len(pixels)], hue[len(pixels):]
    gap = np.abs(np.angle(np.exp(1j * (px[:, None] - ref[None]))))
    return np.where(sat[: len(pixels)] > 0.4, gap.argmin(1), 4)


def test_the_camera_over_a_part_sees_that_part_s_colour_and_never_the_arm(env):
    for k in range(N_PARTS):
        over = np.append(LAYOUT[k], TABLE_Z + InspectionConfig().inspect_height)
        obs, _ = env.reset(seed=0, options={"parts_xy": LAYOUT, "start": over})
        counts = np.bincount(_hue_class(obs["image"][24:40, 24:40].reshape(-1, 3)), minlength=5)
        # the part fills most of the centre (the gears' bores show the table) and no other part shows there
        assert counts[k] > 0.5 * counts.sum() and counts[:4].sum() == counts[k], (k, counts)
        np.testing.assert_array_equal(obs["image"], env.render_camera(with_robot=True))


def test_image_up_and_right_are_the_keyboard_s_up_and_right(env):
    """A part ahead of the camera along a key's direction shows up on that side of the image."""
    h = InspectionConfig().inspect_height
    for key, (axis, sign) in {2: (0, -1), 0: (1, 1)}.items():  # up: row falls; right: column grows
        start = np.append(LAYOUT[0], TABLE_Z + h) - 0.05 * KEY_DIRECTIONS[key]
        obs, _ = env.reset(seed=0, options={"parts_xy": LAYOUT, "start": start})
        rows, cols = np.nonzero(_hue_class(obs["image"].reshape(-1, 3)).reshape(64, 64) == 0)
        centroid = (rows.mean(), cols.mean())
        assert sign * (centroid[axis] - 31.5) > 8, (key, centroid)


def test_parts_count_only_in_order(env):
    h = InspectionConfig().inspect_height
    obs, _ = env.reset(seed=0, options={"parts_xy": LAYOUT, "start": np.append(LAYOUT[1], TABLE_Z + h)})
    for _ in range(3):
        obs, *_ = env.step(np.zeros(3))
    assert obs["n_visited"][0] == 0  # over part 1 before part 0
    obs, _ = env.reset(seed=0, options={"parts_xy": LAYOUT, "start": np.append(LAYOUT[0], TABLE_Z + h)})
    assert obs["n_visited"][0] == 1
    with pytest.raises(InvalidInputError, match="reachable box"):
        env.reset(seed=0, options={"parts_xy": LAYOUT + np.array([0.5, 0.0])})


@pytest.mark.parametrize("is_moving", [False, True])
def test_the_expert_inspects_all_parts_in_order(is_moving):
    env = InspectionEnv(moving=is_moving, render=False)
    for seed in (0, 1, 2):
        info, visits, eef, parts = _run_expert(env, seed)
        assert info["success"] and info["steps"] < env.config.max_steps
        assert visits == sorted(visits) and np.diff(visits).max() == 1
        assert (min_part_distances(eef, parts) < env.config.visit_radius).all()
        if is_moving:
            assert np.linalg.norm(parts[-1] - parts[0], axis=-1).min() > 0.01


def test_moving_parts_move_smoothly_and_deterministically(moving):
    env = moving
    obs, _ = env.reset(seed=3)
    first, img0 = obs["parts"], obs["image"]
    track = [first]
    for _ in range(30):
        obs, *_ = env.step(np.zeros(3))
        track.append(obs["parts"])
    track = np.array(track)
    per_step = np.linalg.norm(np.diff(track, axis=0), axis=-1)
    cfg = env.config
    assert per_step.max() <= cfg.motion_speed / cfg.control_hz + 1e-9
    assert per_step.min() > 0.3 * cfg.motion_speed / cfg.control_hz
    assert (track[:, :, 2] == TABLE_Z).all()
    again, _ = env.reset(seed=3)
    np.testing.assert_array_equal(again["parts"], first)
    np.testing.assert_array_equal(again["image"], img0)


def test_snapshot_restore_replays_the_same_future(moving):
    env = moving
    env.reset(seed=4)
    for _ in range(5):
        env.step(np.array([0.01, 0.01, -0.01]))
    snap = env.snapshot()
    a = [env.step(np.array([0.02, 0.0, 0.0]))[0] for _ in range(3)]
    env.reset(seed=99)
    env.restore(snap)
    b = [env.step(np.array([0.02, 0.0, 0.0]))[0] for _ in range(3)]
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x["image"], y["image"])
        np.testing.assert_allclose(x["eef_pos"], y["eef_pos"])
        np.testing.assert_array_equal(x["parts"], y["parts"])


def test_keyboard_demonstrator_with_simulated_keys_completes_the_task():
    env = InspectionEnv(render=False)
    obs, _ = env.reset(seed=5)
    person = KeyboardInspection(SimulatedInspectionKeys())
    rng = np.random.default_rng(0)
    info = {"success": False}
    for _ in range(env.config.max_steps):
        a = person.act(obs, rng)
        assert np.isclose(np.linalg.norm(a), env.config.max_step)
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
    assert info["success"]
    np.testing.assert_allclose(np.linalg.norm(KEY_DIRECTIONS, axis=1), 1.0)
    with pytest.raises(InvalidInputError, match="key index"):
        KeyboardInspection(type("K", (), {"key": lambda self, o, r: 10})()).act(obs, rng)


def test_min_part_distances_on_a_hand_made_trajectory():
    h = 0.1
    parts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    eef = np.array([[0.0, 0.0, h + 0.05], [0.5, 0.0, h], [1.0, 0.3, h]])
    d = min_part_distances(eef, parts, height=h)
    np.testing.assert_allclose(d, [0.05, 0.3, np.hypot(1.0, 0.05), 0.7])
    # moving parts are compared at the same time step: part 1 passes under the camera at t = 1 only
    moving = np.repeat(parts[None], 3, axis=0)
    moving[1, 1] = [0.5, 0.0, 0.0]
    assert min_part_distances(eef, moving, height=h)[1] == pytest.approx(0.0)
    with pytest.raises(InvalidInputError, match="parts must be"):
        min_part_distances(eef, moving[:2], height=h)
