"""The tabletop pick-and-place task: env, skills, the path summary and its decoder."""

import copy

import numpy as np
import pytest

from skillweave.compose.composer import run_activation
from skillweave.specify.bezier import bezier_path
from skillweave.specify.demonstrators import is_valid
from skillweave.specify.scenes import Scene, Symbol
from skillweave.tasks.tabletop import GOAL, ROUTES, START, TabletopEnv, apex_path, demonstrate, make_library


def _run(route: str, seed: int = 3, scene: Scene | None = None) -> TabletopEnv:
    lib = {s.name: s for s in make_library()}
    env = TabletopEnv()
    obs, _ = env.reset(seed=seed, options={"scene": scene} if scene else None)
    rng = np.random.default_rng(0)
    done = False
    for name in ("pick", route, "place"):
        assert lib[name].can_start(obs), name
        obs, _, done, _, _ = run_activation(lib[name], env, obs, rng, 80)
    assert done and env.placed
    return env


@pytest.mark.parametrize("route", list(ROUTES))
def test_every_route_places_the_object_along_its_curve(route):
    env = _run(route)
    path = env.carried_path()
    assert np.linalg.norm(path[0] - START) < 0.03 and np.linalg.norm(path[-1] - GOAL) < 0.05
    curve = bezier_path(np.array(ROUTES[route]), START, GOAL, 200)
    assert np.min(np.linalg.norm(path[:, None] - curve[None], axis=-1), axis=1).max() < 0.03


def test_skills_apply_only_in_their_phase():
    lib = {s.name: s for s in make_library()}
    env = TabletopEnv()
    obs, _ = env.reset(seed=0)
    assert lib["pick"].can_start(obs)
    assert not any(lib[r].can_start(obs) for r in ROUTES) and not lib["place"].can_start(obs)


def test_the_user_types_disagree_about_the_routes():
    glass = Scene([Symbol("glass", 0.5, 0.5, 0.045), Symbol("plate", 0.7, 0.3, 0.085)])
    ok = {r: [bool(is_valid([_run(r, scene=glass).carried_path()], glass, t)[0])
              for t in ("careful", "normal", "aggressive")] for r in ("direct_route", "careful_left")}
    assert ok["direct_route"] == [False, False, True]  # straight over the glass: only the aggressive user accepts
    assert ok["careful_left"] == [True, True, False]  # a wide detour: too long for the aggressive user


def test_apex_decoder_reproduces_the_route_and_env_deep_copies():
    env = _run("via_left")
    curve = apex_path(env._obs()[None])[0]
    target = bezier_path(np.array(ROUTES["via_left"]), START, GOAL, len(curve))
    assert np.abs(curve - target).max() < 0.02
    straight = apex_path(np.array([[0.1, 0.1, 0, 0, *START]]))[0]
    assert np.allclose(straight, bezier_path(0.5 * (START + GOAL), START, GOAL, len(straight)))
    twin = copy.deepcopy(env)
    assert np.array_equal(twin.carried_path(), env.carried_path()) and twin.scene is not env.scene


def test_demonstrations_cover_the_routes():
    eps = demonstrate([0, 1, 2, 3, 4], make_library())
    assert [e.metadata["skills"][1] for e in eps] == list(ROUTES)
    assert all(e.features["observation.state"].shape[1] == 4 for e in eps)
