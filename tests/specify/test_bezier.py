import numpy as np
import pytest

from skillweave.core.validation import InvalidInputError
from skillweave.specify.bezier import bezier_path, fit_control_point, fit_control_points

START, GOAL = np.array([0.08, 0.08]), np.array([0.92, 0.92])


def test_fit_inverts_path_for_any_length():
    rng = np.random.default_rng(0)
    z = rng.uniform(0.0, 1.0, size=(30, 2))
    for i, zi in enumerate(z):
        pts = bezier_path(zi, START, GOAL, (9, 30, 60)[i % 3])
        est = fit_control_point(pts, START, GOAL)
        dense, fitted = bezier_path(zi, START, GOAL, 300), bezier_path(est, START, GOAL, 300)
        assert np.linalg.norm(dense[:, None] - fitted[None], axis=-1).min(1).max() < 0.01  # same path
        if abs(zi[0] - zi[1]) > 0.3:  # clearly bent: the control point itself is identifiable
            assert np.linalg.norm(est - zi) < 0.03
    arc = bezier_path(z, START, GOAL, 50)
    assert arc.shape == (30, 50, 2)
    np.testing.assert_allclose(arc[:, 0], np.broadcast_to(START, (30, 2)))
    np.testing.assert_allclose(arc[:, -1], np.broadcast_to(GOAL, (30, 2)))


def test_fit_is_least_squares_on_noisy_sequences():
    rng = np.random.default_rng(1)
    z = np.array([0.2, 0.8])
    trs = []
    for n in (30, 45, 60):
        t = np.sort(np.concatenate([[0, 1], rng.uniform(0, 1, n - 2)]))
        pts = (1 - t)[:, None] ** 2 * START + (2 * t * (1 - t))[:, None] * z + (t**2)[:, None] * GOAL
        pts[1:-1] += rng.normal(0, 0.003, (n - 2, 2))
        trs.append(pts)
    est = fit_control_points(trs, START, GOAL)
    assert est.shape == (3, 2)
    assert np.abs(est - z).max() < 0.03


def test_bad_endpoints_and_shapes_are_rejected():
    pts = bezier_path(np.array([0.5, 0.5]), START, GOAL, 20)
    with pytest.raises(InvalidInputError, match="start"):
        fit_control_point(pts + np.array([0.1, 0.0]), START, GOAL)
    with pytest.raises(InvalidInputError, match="end"):
        fit_control_point(pts[:-3], START, GOAL)
    with pytest.raises(InvalidInputError, match="shape"):
        fit_control_point(pts[:, :1], START, GOAL)
    bad = pts.copy()
    bad[3, 0] = np.nan
    with pytest.raises(InvalidInputError, match="non-finite"):
        fit_control_point(bad, START, GOAL)
