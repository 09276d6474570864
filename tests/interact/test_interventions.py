import numpy as np
import pytest

from skillweave.core.validation import InvalidInputError
from skillweave.interact.interventions import (
    InterventionConfig,
    InterventionController,
    Strategy,
    cosine_distance,
    orthogonal_direction,
)


def test_cosine_distance_and_orthogonal_direction():
    assert cosine_distance(np.array([1.0, 0]), np.array([2.0, 0])) == pytest.approx(0.0)
    assert cosine_distance(np.array([1.0, 0]), np.array([-1.0, 0])) == pytest.approx(2.0)
    assert cosine_distance(np.zeros(2), np.array([1.0, 0])) == 1.0
    rng = np.random.default_rng(0)
    for d in (2, 3, 7):
        a = rng.normal(size=d)
        v = orthogonal_direction(a, rng)
        assert abs(v @ a) < 1e-9
        assert np.linalg.norm(v) == pytest.approx(1.0)


def _run(strategy, demo, pi, steps=60, **kw):
    cfg = InterventionConfig(window=5, threshold=0.05, magnitude=1.0, gain=0.3, **kw)
    ctl = InterventionController(strategy, cfg, np.random.default_rng(0))
    out = [ctl.step(pi, demo) for _ in range(steps)]
    return ctl, np.array([a for a, _ in out]), np.array([f for _, f in out])


def test_conditional_lfii_intervenes_when_aligned_orthogonally_for_k_steps():
    demo = np.array([0.1, 0.0])
    ctl, executed, flags = _run(Strategy.CONDITIONAL_LFII, demo, demo)
    assert ctl.n_interventions >= 2
    first = np.flatnonzero(flags)[0]
    assert first == 4  # the window (k = 5) must fill first
    assert flags[first : first + 5].all() and not flags[first + 5]
    push = executed[first : first + 5] - demo
    # The attractor sits at M along a direction orthogonal to π's action: the first pull is orthogonal, the
    # orthogonal displacement approaches M(1 − (1 − g)^k), and the spring resists the demonstrator's
    # progress along π (the fixed attractor point does not move with the demonstrator).
    assert abs(push[0, 0]) < 1e-12 and abs(push[0, 1]) == pytest.approx(0.3)
    total = executed[first : first + 5].sum(0)
    assert abs(total[1]) == pytest.approx(1.0 * (1 - 0.7**5), rel=1e-6)
    assert 0 < total[0] < 5 * 0.1


def test_no_intervention_when_misaligned_or_none():
    demo = np.array([0.1, 0.0])
    ctl, _, flags = _run(Strategy.CONDITIONAL_RANDOM, demo, np.array([0.0, 0.1]))
    assert not flags.any() and ctl.n_interventions == 0
    ctl, executed, flags = _run(Strategy.NONE, demo, demo)
    assert not flags.any()
    np.testing.assert_allclose(executed, np.broadcast_to(demo, executed.shape))


def test_random_eps_pushes_one_step_with_expert_magnitude():
    demo = np.array([0.1, 0.0])
    _ctl, executed, flags = _run(Strategy.RANDOM_EPS, demo, np.zeros(2), steps=2000, epsilon=0.05)
    assert 50 < flags.sum() < 150
    pushes = executed[flags] - demo
    np.testing.assert_allclose(np.linalg.norm(pushes, axis=1), 0.1)


def test_bad_config():
    with pytest.raises(InvalidInputError):
        InterventionConfig(window=0)
    with pytest.raises(InvalidInputError):
        InterventionConfig(gain=0.0)


def test_epsilon_greedy_threshold_triggers_even_when_misaligned():
    demo = np.array([0.1, 0.0])
    ctl, _, flags = _run(Strategy.CONDITIONAL_RANDOM, demo, np.array([0.0, 0.1]), explore_epsilon=1.0)
    assert flags.any() and ctl.n_interventions >= 1


@pytest.mark.parametrize("strategy", [Strategy.CONDITIONAL_LFII, Strategy.CONDITIONAL_RANDOM])
def test_active_dims_keep_every_push_in_the_table_plane(strategy):
    """A 3-D end-effector action with pushes in x-y only: the vertical stays the demonstrator's, and LfII's push
    is orthogonal to π's action within the plane (tangential to the way π is going)."""
    demo = np.array([0.02, 0.01, 0.005])
    ctl, executed, flags = _run(strategy, demo, demo, steps=200, active_dims=(0, 1))
    assert ctl.n_interventions >= 5
    push = executed[flags] - demo
    np.testing.assert_allclose(push[:, 2], 0.0, atol=1e-12)
    first = np.flatnonzero(flags)[0]
    in_plane = push[0, :2]  # the first pull of the first push points along its direction
    cos = in_plane @ demo[:2] / (np.linalg.norm(in_plane) * np.linalg.norm(demo[:2]))
    if strategy is Strategy.CONDITIONAL_LFII:
        assert abs(cos) < 1e-9
    assert flags[first : first + 5].all()
    with pytest.raises(InvalidInputError, match="active_dims"):
        InterventionConfig(active_dims=(0, 0))
    ctl = InterventionController(strategy, InterventionConfig(window=1, threshold=2.0, active_dims=(0, 3)),
                                 np.random.default_rng(0))
    with pytest.raises(InvalidInputError, match="do not fit an action of 3 dimensions"):
        ctl.step(demo, demo)
