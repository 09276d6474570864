import numpy as np
import pytest

from skillweave.core.validation import InvalidInputError
from skillweave.skills.dmp import DMPConfig, DMPModel, DMPSkill


def _arcs(n: int, rng) -> list[np.ndarray]:
    out = []
    for _ in range(n):
        s = np.linspace(0, 1, int(rng.integers(30, 60)))[:, None]
        start, goal = rng.uniform(-0.1, 0.1, 2), np.array([1.0, 0.0]) + rng.uniform(-0.05, 0.05, 2)
        out.append(start + s * (goal - start) + np.array([0.0, 0.4]) * np.sin(np.pi * s))
    return out


def test_dmp_reproduces_shape_and_reaches_new_goals(tmp_path):
    rng = np.random.default_rng(0)
    m = DMPModel(2, DMPConfig(execution_time=1.0, dt=0.02)).fit(_arcs(5, rng))
    plan = m.rollout(np.zeros(2), np.array([1.0, 0.0]))
    assert plan.shape == (51, 2)
    assert np.linalg.norm(plan[-1] - [1.0, 0.0]) < 0.05
    assert plan[25, 1] > 0.25  # the demonstrated bulge is kept
    new = m.rollout(np.array([0.2, 0.1]), np.array([0.7, -0.3]))
    assert np.linalg.norm(new[0] - [0.2, 0.1]) < 1e-9 and np.linalg.norm(new[-1] - [0.7, -0.3]) < 0.05
    m.save(tmp_path / "dmp")
    np.testing.assert_allclose(
        DMPModel.load(tmp_path / "dmp").rollout(np.zeros(2), np.ones(2)), m.rollout(np.zeros(2), np.ones(2))
    )


def test_dmp_skill_plays_plan_from_current_state():
    rng = np.random.default_rng(1)
    m = DMPModel(2).fit(_arcs(3, rng))
    skill = DMPSkill("arc", m, goal=lambda s: s["goal"], dims=[0, 1], action="delta")
    shared = {"observation.state": np.array([0.0, 0.0, 9.0]), "goal": np.array([1.0, 1.0])}
    assert skill.can_start(shared)
    skill.on_selected(shared, rng)
    pos = np.zeros(2)
    steps = 0
    while True:
        pos = pos + skill.step({**shared, "observation.state": np.array([*pos, 9.0])})
        steps += 1
        if skill.pterm(shared) == 1.0:
            break
    assert steps == len(skill.plan) and np.linalg.norm(pos - [1, 1]) < 0.05


def test_dmp_bad_demonstrations():
    m = DMPModel(2)
    with pytest.raises(InvalidInputError, match="at least one"):
        m.fit([])
    with pytest.raises(InvalidInputError, match="single point"):
        m.fit([np.zeros((1, 2))])
    with pytest.raises(InvalidInputError, match="shape"):
        m.fit([np.zeros((5, 3))])
    with pytest.raises(InvalidInputError, match="non-finite"):
        m.fit([np.full((5, 2), np.nan)])
