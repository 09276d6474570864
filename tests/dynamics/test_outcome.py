"""Skill models of every family (outcome, retrieval, MDN and Gaussian step models): binary jumps and failure
rates learned on synthetic skills, persistence, rollout collection."""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest

from skillweave.core import IdentityEncoder, InvalidInputError, Skill
from skillweave.core.interfaces import OutcomeModel, OutcomeStatus, StateSpec
from skillweave.data import EpisodeRecorder, load_episodes
from skillweave.dynamics.activations import Activations, load_activation_log, save_activation_log
from skillweave.dynamics.collect import ExplorationSchedule, collect_activations
from skillweave.dynamics.initiation import InitiationModel
from skillweave.dynamics.mlp import DynamicsTrainConfig, MLPDynamics
from skillweave.dynamics.outcome import MLPOutcomeModel, OutcomeConfig
from skillweave.dynamics.retrieval import RetrievalModel

SPEC = StateSpec(3, binary=(1,), categorical={2: 3})


def synthetic_activations(n: int, seed: int = 0) -> Activations:
    """A skill on [x, flag, room]: from x > 0.5 it succeeds w.p. 0.8 (flag 0 → 1, room + 1 mod 3, x + 0.2,
    10 steps); otherwise, and w.p. 0.6 from x ≤ 0.5, it fails after 4 steps with nothing flipped."""
    rng = np.random.default_rng(seed)
    paths, status = [], []
    for _ in range(n):
        s = np.array([rng.uniform(0, 1), 0.0, float(rng.integers(3))])
        ok = rng.random() < (0.8 if s[0] > 0.5 else 0.4)
        e = s.copy()
        if ok:
            e[0] += 0.2
            e[1] = 1.0
            e[2] = (s[2] + 1) % 3
        else:
            e[0] -= 0.1
        steps = 10 if ok else 4
        frac = np.linspace(0, 1, steps + 1)[:, None]
        path = s + frac * (e - s)
        path[1:, 1:] = e[1:]  # discrete dims jump at the first step
        paths.append(path)
        status.append(OutcomeStatus.SUCCESS if ok else OutcomeStatus.FAILURE)
    return Activations(paths, np.array(status))


@pytest.fixture(scope="module")
def fitted() -> tuple[MLPOutcomeModel, Activations]:
    acts = synthetic_activations(2000)
    m = MLPOutcomeModel(SPEC, OutcomeConfig(epochs=100, ensemble=3, n_mixtures=3, seed=0))
    m.fit(acts)
    return m, acts


def test_failure_rates_calibrated_within_0_1(fitted):
    m, _ = fitted
    probe = np.array([[0.8, 0.0, 0.0], [0.75, 0.0, 2.0], [0.2, 0.0, 1.0], [0.25, 0.0, 0.0]])
    p_fail = m.status_probs(probe)[:, OutcomeStatus.FAILURE]
    assert np.abs(p_fail - np.array([0.2, 0.2, 0.6, 0.6])).max() < 0.1
    # the samples' failure frequency follows the same probabilities
    out = m.sample_outcome(probe, 400, np.random.default_rng(1))
    freq = (out.status == OutcomeStatus.FAILURE).mean(1)
    assert np.abs(freq - np.array([0.2, 0.2, 0.6, 0.6])).max() < 0.1
    assert isinstance(m, OutcomeModel)


def test_binary_and_categorical_jumps_are_predicted_as_such(fitted):
    m, _ = fitted
    s = np.array([[0.8, 0.0, 1.0]])
    out = m.sample_outcome(s, 500, np.random.default_rng(2))
    flag, room = out.end[0, :, 1], out.end[0, :, 2]
    assert set(np.unique(flag)) <= {0.0, 1.0} and set(np.unique(room)) <= {0.0, 1.0, 2.0}
    ok = out.status[0] == OutcomeStatus.SUCCESS
    # a success flips the flag and advances the room; the mixture keeps the two correlated
    assert flag[ok].mean() > 0.9 and (room[ok] == 2.0).mean() > 0.9
    assert abs(flag.mean() - 0.8) < 0.1
    # durations: ~10 steps when it succeeds, ~4 when it fails
    assert abs(np.median(out.duration[0, ok]) - 10) < 2 and abs(np.median(out.duration[0, ~ok]) - 4) < 1.5
    # a Gaussian step model rolled over the same activations smears the flag between 0 and 1
    x, y = synthetic_activations(1200).transitions(pad_to=10)
    step = MLPDynamics(3, hidden=32, n_mixtures=1)
    step.fit(x, y, DynamicsTrainConfig(epochs=5, seed=0))
    flags = step.sample(s, 10, 200, np.random.default_rng(3))[0, :, -1, 1]
    assert not np.isin(np.round(flags, 3), (0.0, 1.0)).all()


def test_ensemble_spread_is_larger_away_from_the_data(fitted):
    m, _ = fitted
    near = m.epistemic(np.array([[0.6, 0.0, 0.0]]))
    far = m.epistemic(np.array([[6.0, 0.0, 0.0]]))
    assert far[0] > near[0]


def test_outcome_model_save_load_and_bad_checkpoints(fitted, tmp_path):
    m, _ = fitted
    m.save(tmp_path / "om")
    back = MLPOutcomeModel.load(tmp_path / "om")
    s = np.array([[0.6, 0.0, 2.0]])
    a = m.sample_outcome(s, 8, np.random.default_rng(5))
    b = back.sample_outcome(s, 8, np.random.default_rng(5))
    assert np.array_equal(a.end, b.end) and np.array_equal(a.status, b.status)
    norm = tmp_path / "om" / "normalization.json"
    norm.write_text(norm.read_text().replace('"delta_scale": [', '"delta_scale": [0.0, '))
    with pytest.raises(InvalidInputError, match=r"normalization\.json"):  # edited after saving: the hash differs
        MLPOutcomeModel.load(tmp_path / "om")
    bad = copy.deepcopy(m)
    bad.delta_scale = np.zeros_like(bad.delta_scale)  # saved like this: the hash matches, the stats do not
    bad.save(tmp_path / "bad")
    with pytest.raises(InvalidInputError, match="delta_scale must be 1 finite values > 0"):
        MLPOutcomeModel.load(tmp_path / "bad")


def test_outcome_model_rejects_non_binary_flags():
    acts = Activations([np.array([[0.1, 0.5, 0.0], [0.2, 1.0, 1.0]])] * 3, np.zeros(3))
    with pytest.raises(InvalidInputError, match="binary dimension 1"):
        MLPOutcomeModel(SPEC, OutcomeConfig(epochs=1)).fit(acts)


def test_retrieval_follows_recorded_activations(tmp_path):
    acts = synthetic_activations(50, seed=3)
    r = RetrievalModel(acts, n_phases=5, k=5, spec=SPEC)
    s = acts.starts[:2]
    out = r.sample_outcome(s, 10, np.random.default_rng(0))
    ends = acts.ends
    for b in range(2):
        for e in out.end[b]:
            assert np.isclose(ends, e).all(1).any()  # every predicted end is a recorded end
    paths = r.sample(s, 5, 10, np.random.default_rng(0))
    assert paths.shape == (2, 10, 5, 3)
    assert np.allclose(paths[:, :, -1], out.end)
    assert np.allclose(r.status_probs(s).sum(1), 1.0)
    r.save(tmp_path / "r")
    back = RetrievalModel.load(tmp_path / "r")
    assert np.array_equal(back.sample_outcome(s, 10, np.random.default_rng(0)).end, out.end)


def test_retrieval_failure_rates_calibrated_within_0_1_and_flags_jump():
    acts = synthetic_activations(2000, seed=4)
    r = RetrievalModel(acts, n_phases=5, k=25, spec=SPEC)
    rng = np.random.default_rng(0)
    for lo, hi, p_fail in ((0.6, 1.0, 0.2), (0.0, 0.4, 0.6)):
        probe = np.stack([rng.uniform(lo, hi, 40), np.zeros(40), rng.integers(0, 3, 40)], 1)
        assert abs(r.status_probs(probe)[:, OutcomeStatus.FAILURE].mean() - p_fail) < 0.1
        out = r.sample_outcome(probe, 25, rng)
        assert abs((out.status == OutcomeStatus.FAILURE).mean() - p_fail) < 0.1
        ok = out.status == OutcomeStatus.SUCCESS
        # recorded ends: the flag is exactly 1 after a success and 0 after a failure, never in between
        assert np.array_equal(out.end[..., 1], ok.astype(float))


def _flag_transitions(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """One-step transitions of [x, flag]: x drifts by 0.01, an unset flag jumps to 1 w.p. 0.3 per step."""
    rng = np.random.default_rng(seed)
    s = np.stack([rng.uniform(0, 1, n), (rng.random(n) < 0.3).astype(float)], 1)
    s1 = s.copy()
    s1[:, 0] += 0.01 + rng.normal(0, 0.003, n)
    s1[:, 1] = np.maximum(s[:, 1], rng.random(n) < 0.3)
    return s, s1


def test_mdn_step_model_learns_a_binary_jump_that_a_gaussian_smears():
    s, s1 = _flag_transitions(1500, seed=0)
    start = np.array([[0.5, 0.0]])
    near = {}
    for k in (1, 3):
        m = MLPDynamics(2, hidden=32, n_mixtures=k, seed=0)
        m.fit(s, s1, DynamicsTrainConfig(epochs=20, seed=0))
        flag = m.sample(start, 1, 400, np.random.default_rng(1))[0, :, 0, 1]
        near[k] = (np.abs(flag - np.round(flag)) < 0.1).mean()  # samples at 0 or 1, not in between
        if k == 3:
            assert abs((flag > 0.5).mean() - 0.3) < 0.1  # the jump's probability
    assert near[3] > 0.9 and near[1] < 0.6, near


def test_activations_round_trip_and_transitions(tmp_path):
    acts = synthetic_activations(7)
    save_activation_log({"a": acts}, tmp_path / "log")
    back = load_activation_log(tmp_path / "log")["a"]
    assert all(np.array_equal(p, q) for p, q in zip(acts.paths, back.paths))
    assert np.array_equal(back.status, acts.status)
    x, y = acts.transitions(pad_to=12)
    assert len(x) == 7 * 12 and x.shape == y.shape
    with pytest.raises(InvalidInputError, match="non-finite"):
        Activations([np.array([[np.nan, 0.0, 0.0]])], np.zeros(1))


# -- rollout collection on a small deterministic world ------------------------------------------------------
class LineWorld(gym.Env):
    """Position 0..10 on a line; the goal is 10. Deep-copyable (plain Python state)."""

    observation_space = gym.spaces.Box(0, 10, (1,))
    action_space = gym.spaces.Discrete(3)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = int(self.np_random.integers(0, 3))
        return np.array([float(self.x)]), {}

    def step(self, a):
        self.x = int(np.clip(self.x + (-1, 1, 2)[a], 0, 10))
        done = self.x == 10
        return np.array([float(self.x)]), float(done), done, False, {"success": done}


class Move(Skill):
    """Moves by ``action`` until it has moved ``span`` steps or hits the end; from x < ``lo`` it fails."""

    def __init__(self, name: str, action: int, span: int, lo: int = 0) -> None:
        super().__init__(name, gym.spaces.Box(0, 10, (1,)), gym.spaces.Discrete(3))
        self.a, self.span, self.lo = action, span, lo

    def on_selected(self, s, rng):
        super().on_selected(s, rng)
        self.start = float(s[0])

    def observe(self, s):
        return np.asarray(s, np.float32)

    def act(self, o):
        if float(o[0]) < self.lo:
            from skillweave.core.skill import SkillStatus

            self.finish(SkillStatus.FAILURE, "too far left")
        return self.a

    def can_start(self, s):
        return float(s[0]) < 10

    def termination(self, s):
        return float(abs(float(s[0]) - self.start) >= self.span or float(s[0]) in (0.0, 10.0))


def line_skills() -> list[Skill]:
    return [Move("jump", 2, 4, lo=4), Move("walk", 1, 2), Move("back", 0, 1)]


def test_collect_activations_records_every_skill(tmp_path):
    rec = EpisodeRecorder(tmp_path / "rollouts")
    log, init = collect_activations(LineWorld(), line_skills(), IdentityEncoder(), range(6),
                                    ExplorationSchedule(epsilon=0.5, max_activations=6,
                                                        sequences=(("walk", "walk", "jump"),)),
                                    recorder=rec)
    assert set(log) == {"jump", "walk", "back"}
    jump = log["jump"]
    # the jump fails where it starts left of 4 and succeeds right of it: both recorded with their paths
    fails = jump.starts[:, 0] < 4
    assert (jump.status[fails] == OutcomeStatus.FAILURE).all()
    assert (jump.status[~fails] == OutcomeStatus.SUCCESS).all()
    assert init.states.shape[1] == 1 and init.applicable.shape[1] == 3
    eps = load_episodes(tmp_path / "rollouts")
    assert len(eps) == 6 and "skill.index" in eps[0].features
    n_steps = sum(len(a.paths[i]) - 1 for a in log.values() for i in range(len(a)))
    assert sum(len(e) - 1 for e in eps) == n_steps
    m = InitiationModel(init)
    assert m.applicable(np.array([[3.0]]), ["walk", "unknown"]).all()


def test_collection_is_deterministic():
    a, _ = collect_activations(LineWorld(), line_skills(), IdentityEncoder(), range(4), ExplorationSchedule(0.5, 5))
    b, _ = collect_activations(LineWorld(), line_skills(), IdentityEncoder(), range(4), ExplorationSchedule(0.5, 5))
    assert {k: [p.tolist() for p in v.paths] for k, v in a.items()} == {k: [p.tolist() for p in v.paths]
                                                                         for k, v in b.items()}


def test_deepcopy_of_lineworld_is_independent():
    env = LineWorld()
    env.reset(seed=0)
    c = copy.deepcopy(env)
    c.step(2)
    assert c.x != env.x
