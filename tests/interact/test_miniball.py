import miniball
import numpy as np
import pytest

from skillweave.core.validation import InvalidInputError
from skillweave.interact.miniball import frank_wolfe_ball, minimum_enclosing_ball, welzl


@pytest.mark.parametrize("d,n", [(2, 1), (2, 2), (2, 40), (2, 500), (3, 60)])
def test_welzl_matches_reference_package(d, n):
    p = np.random.default_rng(d * 100 + n).normal(size=(n, d))
    ball = welzl(p)
    center, r2 = miniball.get_bounding_ball(p)
    assert ball.exact
    assert ball.radius == pytest.approx(np.sqrt(r2), rel=1e-9, abs=1e-12)
    assert np.allclose(ball.center, center, atol=1e-9)
    assert ball.contains(p).all()


def test_welzl_degenerate_sets():
    # Duplicates and collinear points (affinely dependent boundary sets).
    p = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 0.0]])
    ball = welzl(p)
    assert ball.radius == pytest.approx(1.0)
    assert np.allclose(ball.center, [1.0, 0.0])


@pytest.mark.parametrize("d,n", [(2, 30), (4, 25), (6, 15), (8, 12)])
def test_frank_wolfe_matches_exact_welzl_on_small_cases(d, n):
    p = np.random.default_rng(7 + d).uniform(-1, 1, size=(n, d))
    exact = welzl(p)
    fw = frank_wolfe_ball(p)
    assert fw.exact  # polish certified the support set
    assert fw.radius == pytest.approx(exact.radius, rel=1e-9)
    assert np.allclose(fw.center, exact.center, atol=1e-8)


def test_frank_wolfe_high_dimensional_full_rank():
    # 512-d latent-like data where Welzl-type packages stall: certify minimality via the KKT conditions.
    p = np.random.default_rng(0).normal(size=(300, 512))
    ball = frank_wolfe_ball(p)
    d = np.linalg.norm(p - ball.center, axis=1)
    assert d.max() <= ball.radius * (1 + 1e-9)
    assert ball.exact
    on_boundary = d >= ball.radius * (1 - 1e-7)
    # Centre must be a convex combination of boundary points (optimality of the MEB).
    from scipy.optimize import nnls

    a = np.vstack([p[on_boundary].T, np.ones(on_boundary.sum())])
    b = np.concatenate([ball.center, [1.0]])
    _, resid = nnls(a, b)
    assert resid < 1e-6


def test_auto_and_errors():
    p = np.random.default_rng(1).normal(size=(20, 2))
    assert minimum_enclosing_ball(p).radius == pytest.approx(welzl(p).radius)
    with pytest.raises(InvalidInputError):
        minimum_enclosing_ball(np.zeros((0, 2)))
    with pytest.raises(InvalidInputError):
        minimum_enclosing_ball(np.array([[np.nan, 0.0]]))
    with pytest.raises(InvalidInputError):
        minimum_enclosing_ball(p, method="magic")
