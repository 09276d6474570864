import numpy as np
import pytest

from skillweave.core.validation import InvalidInputError
from skillweave.specify.demonstrators import demonstrate, is_valid, z_valid
from skillweave.specify.scenes import Scene, Symbol, overlay_symbol, random_scene, render


def test_render_and_novel_appearance():
    rng = np.random.default_rng(0)
    sc = random_scene(rng, "train")
    img = render(sc)
    assert img.shape == (100, 100, 3) and img.dtype == np.uint8
    assert any(s.type == "glass" for s in sc.symbols) and 2 <= len(sc.symbols) <= 5
    novel = Scene(sc.symbols, "novel", sc.texture_seed)
    assert np.abs(render(novel).astype(int) - img.astype(int)).sum() > 0
    more = overlay_symbol(img, Symbol("plate", 0.5, 0.5, 0.09), "train")
    assert (more != img).any(axis=-1).sum() > 100


def test_rules_follow_user_types():
    glass = Symbol("glass", 0.5, 0.5, 0.045)
    bowl = Symbol("bowl", 0.24, 0.76, 0.065)
    sc = Scene([glass, bowl])
    straight = np.array([[0.5, 0.5]])  # straight diagonal through the glass
    via_bowl = np.array([[-0.05, 1.05]])  # bends up-left over the bowl, clear of the glass
    assert not z_valid(straight, sc, "careful")[0] and not z_valid(straight, sc, "normal")[0]
    assert z_valid(straight, sc, "aggressive")[0]
    assert not z_valid(via_bowl, sc, "careful")[0]
    assert z_valid(via_bowl, sc, "normal")[0]
    assert not z_valid(via_bowl, sc, "aggressive")[0]
    with pytest.raises(InvalidInputError, match="unknown user type"):
        z_valid(straight, sc, "reckless")


def test_demonstrations_are_balanced_and_labelled_by_the_rule():
    rng = np.random.default_rng(3)
    sc = random_scene(rng)
    for t in ("careful", "normal", "aggressive"):
        trs, v = demonstrate(sc, t, 10, rng)
        if len(trs) < 10:
            continue
        assert v.sum() == 5
        assert len({len(tr) for tr in trs}) > 1  # varying lengths
        np.testing.assert_array_equal(is_valid(trs, sc, t), v)
        for tr in trs:
            np.testing.assert_allclose(tr[0], sc.start)
            np.testing.assert_allclose(tr[-1], sc.goal)
