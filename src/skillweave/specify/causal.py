"""Causal queries on a surrogate validity model (§4.5, Eq. 12-13, Table 4).

The surrogate is any ``predict(images, z, scene, user_type) -> p(valid)``; here the specification
model. Eq. 12: E[p(v | x, do(S := s))] for every type s on the same scenes and trajectories. Eq. 13:
E[p(v | x, do(add item o))] with ``o`` overlaid on the image by a caller-supplied intervention
(nothing here knows about tabletop scenes). Significance: a paired sign-flip permutation test on
per-scene mean differences (scenes are the independent units); a link needs p < ``alpha`` *and* an
effect of at least ``min_effect`` in mean validity, so that a statistically detectable but negligible
drift of a network that should not react does not count as a causal link.

A surrogate may be an ensemble (:class:`SurrogateEnsemble`, independently trained fits on the same
data): the test runs on the ensemble's mean, and each member's own effect is reported beside it
(``effect_members``), so a user can see whether a link is what every fit learned from the data or one
fit's idiosyncrasy.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from skillweave.core.validation import InvalidInputError

Predict = Callable[[np.ndarray, np.ndarray, np.ndarray, str], np.ndarray]
"""``predict(images, z, scene, user_type)`` → p(valid), shape (n,), or one row per member, shape (m, n)."""
Intervention = Callable[[np.ndarray, int, np.random.Generator], np.ndarray]


@dataclass(frozen=True)
class CausalConfig:
    """Test settings: permutations, significance level, smallest effect counted as a link, repeats."""

    n_permutations: int = 5000
    alpha: float = 0.01
    min_effect: float = 0.05
    n_repeats: int = 3  # independent random placements of the added item per scene
    seed: int = 0


def paired_permutation_test(a: np.ndarray, b: np.ndarray, n_permutations: int,
                            rng: np.random.Generator) -> float:
    """Two-sided p-value of mean(a − b) ≠ 0 by random sign flips of the paired differences, shape (n,)."""
    d = np.asarray(a, float) - np.asarray(b, float)
    if d.ndim != 1 or len(d) < 2:
        raise InvalidInputError(f"need at least two paired units, got {d.shape}")
    obs = abs(d.mean())
    signs = rng.choice([-1.0, 1.0], size=(n_permutations, len(d)))
    null = np.abs((signs * d).mean(1))
    return float((1 + (null >= obs - 1e-12).sum()) / (n_permutations + 1))


class SurrogateEnsemble:
    """Mean prediction of several surrogates (e.g. fits of one model with different seeds).

    Args:
        models: objects with ``predict_proba(images, z, user_type, scene=None) -> array, shape (n,)``.
    """

    def __init__(self, models: Sequence) -> None:
        if not models:
            raise InvalidInputError("a surrogate ensemble needs at least one model")
        self.models = list(models)

    @classmethod
    def fit(cls, data, configs: Sequence, first=None) -> SurrogateEnsemble:
        """Fit one :class:`~skillweave.specify.model.SpecificationModel` per ``configs`` entry on ``data``;
        ``first``: an already fitted model that stands for the first config (it is used only when it was
        trained with as many steps as the configs, else it is fitted again with them)."""
        from skillweave.specify.model import SpecificationModel  # torch, only where a fit is asked for

        configs = list(configs)
        fits = [first] if first is not None and configs and first.cfg.steps == configs[0].steps else []
        fits += [SpecificationModel(c).fit(data) for c in configs[len(fits):]]
        return cls(fits)

    def predict_members(self, images: np.ndarray, z: np.ndarray, user_type, scene: np.ndarray | None = None
                        ) -> np.ndarray:
        """Every member's p(valid); array, shape (n_members, n)."""
        return np.stack([m.predict_proba(images, z, user_type, scene=scene) for m in self.models])

    def predict_proba(self, images: np.ndarray, z: np.ndarray, user_type, scene: np.ndarray | None = None
                      ) -> np.ndarray:
        """The members' mean p(valid); array, shape (n,)."""
        return self.predict_members(images, z, user_type, scene).mean(0)


def twin_rng(rng: np.random.Generator) -> np.random.Generator:
    """A generator in ``rng``'s current state: a second analysis draws the same random paths as the first."""
    twin = np.random.default_rng()
    twin.bit_generator.state = rng.bit_generator.state
    return twin


def scene_means(p: np.ndarray, scene: np.ndarray, n_scenes: int) -> np.ndarray:
    """Mean of p over the trajectories of each scene: p shape (n,) → (n_scenes,), or (m, n) → (m, n_scenes)."""
    count = np.maximum(np.bincount(scene, minlength=n_scenes), 1)
    p = np.asarray(p, float)
    out = np.stack([np.bincount(scene, weights=row, minlength=n_scenes) for row in _members(p)]) / count
    return out[0] if p.ndim == 1 else out


def _members(p: np.ndarray) -> np.ndarray:
    """Predictions as (n_members, ...): a single surrogate's (n,) becomes (1, n)."""
    p = np.asarray(p, float)
    return p[None] if p.ndim == 1 else p


def type_effects(predict: Predict, images: np.ndarray, z: np.ndarray, scene: np.ndarray,
                 user_types: Sequence[str], cfg: CausalConfig) -> dict:
    """Eq. 12: per-type mean validity and pairwise permutation p-values on the same (scene, z).

    Returns:
        {"p_valid": {type: float}, "p_values": {a: {b: float}}, "links": {a: {b: bool}}}
    """
    rng = np.random.default_rng(cfg.seed)
    per = {t: scene_means(_members(predict(images, z, scene, t)), scene, len(images)).mean(0) for t in user_types}
    out: dict = {"p_valid": {t: float(v.mean()) for t, v in per.items()}, "p_values": {}, "links": {}}
    for a in user_types:
        out["p_values"][a], out["links"][a] = {}, {}
        for b in user_types:
            if a == b:
                continue
            p = paired_permutation_test(per[a], per[b], cfg.n_permutations, rng)
            out["p_values"][a][b] = p
            out["links"][a][b] = bool(p < cfg.alpha and abs(per[a].mean() - per[b].mean()) >= cfg.min_effect)
    return out


def symbol_effects(predict: Predict, images: np.ndarray, z: np.ndarray, scene: np.ndarray,
                   user_types: Sequence[str], interventions: dict[str, Intervention], cfg: CausalConfig) -> dict:
    """Eq. 13 for every (type, item): mean validity without / with the item added, p-values, links.

    Args:
        predict: the surrogate.
        images: array, shape (n_scenes, H, W, 3); z: array, shape (n, 2); scene: int array, shape (n,).
        interventions: item name → ``f(image, scene_index, rng) -> image`` adding one such item.

    Returns:
        {"p_valid": {type: {"none" | item: float}}, "p_values": {type: {item: float}},
         "links": {type: {item: bool}}, "effect": {type: {item: float}},
         "effect_members": {type: {item: [float] * n_members}}}: the test runs on the members' mean.
    """
    rng = np.random.default_rng(cfg.seed)
    n = len(images)
    edited = {
        o: [np.stack([f(images[i], i, rng) for i in range(n)]) for _ in range(cfg.n_repeats)]
        for o, f in interventions.items()
    }
    res: dict = {"p_valid": {}, "p_values": {}, "links": {}, "effect": {}, "effect_members": {}}
    for t in user_types:
        base_m = scene_means(_members(predict(images, z, scene, t)), scene, n)  # (members, scenes)
        base = base_m.mean(0)
        res["p_valid"][t] = {"none": float(base.mean())}
        res["p_values"][t], res["links"][t], res["effect"][t], res["effect_members"][t] = {}, {}, {}, {}
        for o, reps in edited.items():
            do_m = np.mean([scene_means(_members(predict(im, z, scene, t)), scene, n) for im in reps], axis=0)
            do = do_m.mean(0)
            p = paired_permutation_test(do, base, cfg.n_permutations, rng)
            eff = float(do.mean() - base.mean())
            res["p_valid"][t][o] = float(do.mean())
            res["p_values"][t][o] = p
            res["effect"][t][o] = eff
            res["effect_members"][t][o] = [float(v) for v in do_m.mean(1) - base_m.mean(1)]
            res["links"][t][o] = bool(p < cfg.alpha and abs(eff) >= cfg.min_effect)
    return res
