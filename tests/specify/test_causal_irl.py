import numpy as np
import pytest
import torch

from skillweave.core.validation import InvalidInputError
from skillweave.specify.causal import (
    CausalConfig,
    SurrogateEnsemble,
    paired_permutation_test,
    symbol_effects,
    type_effects,
)
from skillweave.specify.irl import MaxEntIRL
from skillweave.specify.tabletop import make_split

torch.set_num_threads(1)


def test_permutation_test_separates_effect_from_noise():
    rng = np.random.default_rng(0)
    a = rng.normal(0, 1, 40)
    assert paired_permutation_test(a + 0.8, a + rng.normal(0, 0.1, 40), 2000, rng) < 0.01
    assert paired_permutation_test(a, a + rng.normal(0, 0.1, 40), 2000, rng) > 0.01


def test_links_recover_a_known_surrogate():
    """A surrogate where type 'red' reacts to red pixels and type 'calm' to nothing."""
    rng = np.random.default_rng(1)
    images = np.full((20, 100, 100, 3), 128, np.uint8)
    z = rng.uniform(0, 1, (20 * 8, 2))
    scene = np.repeat(np.arange(20), 8)

    def predict(ims, zz, sc, t):
        red = (ims[..., 0].astype(int) - ims[..., 1]).clip(0).mean((1, 2)) / 255
        base = 0.3 + 0.4 * zz[:, 0]
        return base - (2.0 * red[sc] if t == "red" else 0.0)

    def add(colour):
        def f(im, i, r):
            out = im.copy()
            x, y = r.integers(10, 70, 2)
            out[y:y + 20, x:x + 20] = colour
            return out
        return f

    cfg = CausalConfig(n_permutations=1000)
    res = symbol_effects(predict, images, z, scene, ("red", "calm"),
                         {"tomato": add((250, 20, 20)), "cloth": add((20, 20, 250))}, cfg)
    assert res["links"] == {"red": {"tomato": True, "cloth": False}, "calm": {"tomato": False, "cloth": False}}
    assert res["p_values"]["red"]["tomato"] < 0.01
    typ = type_effects(predict, images, z, scene, ("red", "calm"), cfg)
    assert not typ["links"]["red"]["calm"]  # no red in the scenes: the types agree


def test_ensemble_reports_each_members_effect_and_tests_their_mean():
    """Two fits that react to red by different amounts: the mean decides the link, each effect is reported."""

    class Fit:
        def __init__(self, gain):
            self.gain = gain

        def predict_proba(self, ims, zz, t, scene=None):
            red = (ims[..., 0].astype(int) - ims[..., 1]).clip(0).mean((1, 2)) / 255
            return 0.6 - self.gain * red[scene]

    rng = np.random.default_rng(3)
    images = np.full((16, 100, 100, 3), 128, np.uint8)
    z = rng.uniform(0, 1, (16 * 4, 2))
    scene = np.repeat(np.arange(16), 4)
    ens = SurrogateEnsemble([Fit(1.0), Fit(3.0)])
    assert ens.predict_members(images, z, "a", scene).shape == (2, len(z))
    np.testing.assert_allclose(ens.predict_proba(images, z, "a", scene), 0.6)

    def tomato(im, i, r):
        out = im.copy()
        out[20:40, 20:40] = (250, 20, 20)
        return out

    def predict(ims, zz, sc, t):
        return ens.predict_members(ims, zz, t, scene=sc)

    res = symbol_effects(predict, images, z, scene, ("a",), {"tomato": tomato}, CausalConfig(n_permutations=200))
    red = (250 - 20) * 400 / 100**2 / 255  # the added square: its mean red-over-green excess
    np.testing.assert_allclose(res["effect_members"]["a"]["tomato"], [-red, -3 * red], rtol=1e-6)
    np.testing.assert_allclose(res["effect"]["a"]["tomato"], -2 * red, rtol=1e-6)
    assert res["links"]["a"]["tomato"]
    with pytest.raises(InvalidInputError, match="at least one model"):
        SurrogateEnsemble([])


def test_irl_learns_length_preference_of_aggressive_user():
    rng = np.random.default_rng(2)
    split = make_split(rng, 6, 10, "train", user_types=("aggressive",))
    data = split.all()
    irl = MaxEntIRL().fit(data)
    p = irl.predict_proba(split.images, data.z, "aggressive", data.scene)
    assert ((p > 0.5) == data.valid).mean() > 0.8
