"""Beam search and MCTS over skill sequences (compose/planning.py) on the detour task, where greedy Eq. 10
walks into a pocket by construction: the GSE is learned from 5 demonstrations, outcome models and initiation
sets from collect_activations rollouts (design seeds); evaluation on held-out seeds."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from skillweave.compose import Composer, ComposerConfig
from skillweave.compose.planning import BeamPlanner, MCTSPlanner, PlanResult
from skillweave.core.validation import InvalidInputError
from skillweave.experiments import sequence_planning as sp
from skillweave.tasks.detour import DetourEncoder, DetourEnv, make_library

EVAL = [20_000 + i for i in range(6)]
WALL_TOP = 6.2


@pytest.fixture(scope="module")
def setup():
    cfg = replace(sp.make_config(quick=True), eval_seeds=len(EVAL))
    assert not set(EVAL) & {s for v in sp.design_seeds(cfg).values() for s in v}
    return cfg, sp.learn_models(cfg)


def _runs(models, cfg, planner=None):
    out = []
    for s in EVAL:
        decs = []
        c = sp.make_composer(models, cfg, planner)
        tr = c.run(DetourEnv(), seed=s, observer=lambda d, *_, out=decs: out.append(d))
        out.append((tr, decs))
    return out


def test_planners_beat_greedy_on_the_detour(setup):
    cfg, models = setup
    greedy = _runs(models, cfg)
    assert not any(t.success for t, _ in greedy)
    # greedy heads east into the pocket and never gets above the wall
    assert all(t.sequence[0] in ("E", "NE") for t, _ in greedy)
    assert all(max(d.state[1] for d in t.decisions) < WALL_TOP for t, _ in greedy)
    for planner in (BeamPlanner(depth=3), MCTSPlanner(depth=3)):
        runs = _runs(models, cfg, planner)
        assert all(t.success for t, _ in runs), [t.sequence for t, _ in runs]
        for t, decs in runs:
            first = decs[0]
            # the regressive first step: Eq. 10 alone scores it below its own argmax
            best_greedy = max(v for v in first.greedy_scores.values() if v is not None)
            assert first.greedy_scores[first.chosen] < best_greedy - 0.05
            assert first.plan.plan[0] == first.chosen and 2 <= len(first.plan.plan) <= 3
            assert any(d.state[1] > WALL_TOP for d in t.decisions)  # went round, above the wall
            assert t.n_activations <= 6


def test_depth_one_is_eq10(setup):
    cfg, models = setup
    obs, _ = DetourEnv().reset(seed=EVAL[0])
    plain = sp.make_composer(models, cfg).decide(obs, np.random.default_rng(3))
    for planner in (BeamPlanner(depth=1), MCTSPlanner(depth=1)):
        d = sp.make_composer(models, cfg, planner).decide(obs, np.random.default_rng(3))
        assert d.chosen == plain.chosen
        assert d.scores == pytest.approx({k: v for k, v in plain.scores.items()})
        assert d.plan.nodes == sum(v is not None for v in plain.scores.values()) and d.plan.depth == 1
        assert d.plan.calls == 0


def test_node_counts_and_shapes(setup):
    cfg, models = setup
    obs, _ = DetourEnv().reset(seed=EVAL[1])
    n_skills = 9
    for depth in (2, 3):
        d = sp.make_composer(models, cfg, BeamPlanner(depth=depth, width=5)).decide(obs, np.random.default_rng(0))
        r = d.plan
        assert isinstance(r, PlanResult) and r.depth == depth and r.calls == depth - 1
        roots = sum(v is not None for v in d.greedy_scores.values())
        assert roots < r.nodes <= roots + roots * n_skills + (depth - 2) * 5 * n_skills
        assert set(r.scores) == {n for n, v in d.greedy_scores.items() if v is not None}
        assert 1 <= len(r.plan) <= depth and r.value == pytest.approx(max(r.scores.values()))
        m = sp.make_composer(models, cfg, MCTSPlanner(depth=depth, iterations=2, leaves=3)).decide(
            obs, np.random.default_rng(0)).plan
        assert m.calls <= 2 and roots < m.nodes <= roots + 2 * 3 * n_skills and m.depth <= depth
        assert m.value == pytest.approx(max(m.scores.values()))
    assert d.seconds < 1.0


def test_planner_and_lookahead_do_not_mix(setup):
    _, models = setup
    lib = make_library()
    for s in lib:
        s.dynamics = models["outcome"][s.name]
    with pytest.raises(InvalidInputError, match=r"replaces ComposerConfig\.lookahead"):
        Composer(lib, models["gse"], DetourEncoder(), ComposerConfig(lookahead=2), planner=BeamPlanner())
    with pytest.raises(ValueError):
        BeamPlanner(depth=0)
    with pytest.raises(ValueError):
        MCTSPlanner(leaves=0)


def test_progress_aware_selection_escapes_the_pocket(setup):
    cfg, models = setup
    a = sp.evaluate(sp.make_composer(models, cfg), EVAL[:3], models["gse"])
    b = sp.evaluate(sp.make_composer(models, cfg, stall=True), EVAL[:3], models["gse"])
    c = sp.evaluate(sp.make_composer(models, cfg, progress=True), EVAL[:3], models["gse"])
    p = sp.evaluate(sp.make_composer(models, cfg, BeamPlanner(depth=3)), EVAL[:3], models["gse"])
    assert a["wasted_activations_mean"] > 3 and b["wasted_activations_mean"] > 3  # the cooldown alone cannot escape
    assert a["success_rate"] == b["success_rate"] == 0.0 and a["repeated_stalls_mean"] > 1
    # the plateau memory discounts every way back into the pocket: greedy leaves it and reaches the goal
    assert c["success_rate"] == 1.0 and c["wasted_activations_mean"] < a["wasted_activations_mean"]
    assert p["wasted_activations_mean"] < 1 and p["nodes_max"] > 9


# -- exactness on a deterministic toy: a complete search equals the composer's exhaustive lookahead --------


class _Shift:
    """Deterministic outcome model: the activation moves the state by ``a`` (clipped to [0, 9])."""

    def __init__(self, a: float) -> None:
        self.a = a

    def _end(self, states):
        return np.clip(np.asarray(states, float) + self.a, 0, 9)

    def sample_outcome(self, states, n, rng):
        from skillweave.core.interfaces import OutcomeSample

        e = np.repeat(self._end(states)[:, None], n, 1)
        return OutcomeSample(e, np.zeros(e.shape[:2], int), np.ones(e.shape[:2]))

    def sample(self, states, n_steps, n_samples, rng):
        e = self._end(states)
        return np.broadcast_to(e[:, None, None], (len(e), n_samples, n_steps, e.shape[1])).copy()


class _Bumpy:
    table = np.array([0.0, 0.1, 0.45, 0.5, 0.05, 0.2, 0.3, 0.7, 0.8, 1.0])

    def score(self, states):
        return self.table[np.clip(np.rint(np.asarray(states)[:, 0]), 0, 9).astype(int)]


def _toy(planner=None, lookahead=1):
    import gymnasium as gym

    from skillweave.core import IdentityEncoder, Skill

    class Jump(Skill):
        def __init__(self, name, a):
            super().__init__(name, gym.spaces.Box(0, 9, (1,)), gym.spaces.Box(-9, 9, (1,)), _Shift(a))

        def observe(self, s):
            return np.asarray(s, np.float32)

        def act(self, o):
            return np.array([0.0], np.float32)

        def can_start(self, s):
            return True

        def termination(self, s):
            return 1.0

    lib = [Jump(n, a) for n, a in (("up3", 3), ("up1", 1), ("down1", -1), ("up2", 2))]
    return Composer(lib, _Bumpy(), IdentityEncoder(),
                    ComposerConfig(horizon=1, n_samples=2, lookahead=lookahead, lookahead_samples=1), planner=planner)


@pytest.mark.parametrize("start", [0.0, 1.0, 4.0])
def test_complete_search_equals_the_exhaustive_lookahead(start):
    obs = np.array([start])
    ref = _toy(lookahead=3).decide(obs, np.random.default_rng(0))
    beam = _toy(BeamPlanner(depth=3, width=64, discount=1.0, allow_repeat=False, particles=2))
    mcts = _toy(MCTSPlanner(depth=3, iterations=50, leaves=4, discount=1.0, allow_repeat=False, particles=2))
    for c in (beam, mcts):
        d = c.decide(obs, np.random.default_rng(0))
        assert d.scores == pytest.approx(ref.scores) and d.chosen == ref.chosen
        assert d.plan.nodes == 4 + 4 * 3 + 4 * 3 * 3  # every sequence without an immediate repeat
    if start == 0.0:  # up3, up2, up3: 0 → 3 → 5 → 8, G = 0.8 (up2 twice in a row is not allowed here)
        assert ref.chosen == "up3" and ref.scores["up3"] == pytest.approx(0.8)
        assert beam.decide(obs, np.random.default_rng(0)).plan.plan == ["up3", "up2", "up3"]


class _FirstCoordinate:
    """G(s) = s[0]: progress is moving right."""

    def score(self, states):
        return np.asarray(states, float)[:, 0]


def test_stall_penalty_memory_discounts_returns_to_a_plateau_and_clears_on_a_new_best():
    from skillweave.compose.composer import Cooldowns, Decision

    cfg = ComposerConfig(stall_penalty=0.5, stall_radius=0.1, stall_tolerance=1e-3)
    comp = type("C", (), {"scorer": _FirstCoordinate(), "_argmax": Composer._argmax, "config": cfg})()
    cd = Cooldowns(cfg)
    here, best, back = np.array([0.5, 0.0]), np.array([0.9, 0.0]), np.array([0.5, 0.0])
    assert cd.check_progress(comp, "right", here, best) == 0.9 and not cd.plateau  # a new best
    cd.check_progress(comp, "left", best, back)  # no new best: "back" is a plateau state
    ends = {"right": np.full((4, 1, 2), [0.9, 0.0]), "left": np.full((4, 1, 2), [0.5, 0.0]),
            "up": np.full((4, 1, 2), [0.52, 0.3])}
    dec = Decision("left", {"left": 0.8, "right": 0.7, "up": 0.6}, ends, {}, state=best)
    cd.discount(comp, dec)  # left ends on the plateau and already stalled from here: two penalties
    assert dec.scores == {"left": pytest.approx(-0.2), "right": 0.7, "up": 0.6} and dec.chosen == "right"
    cd.check_progress(comp, "up", best, np.array([1.2, 0.0]))
    assert not cd.plateau and not cd.stalled_from  # a new best clears the memory
