"""Lookahead over skills (ComposerConfig.lookahead) and the selection diagnostic, on a greedy trap.

State [x, grasp]: a wrong grasp scores higher right away (x = 4 vs 3) but dooms the insert that follows;
Eq. 10 (one skill ahead) takes it, a two-skill lookahead over learned outcome models does not.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from skillweave.compose import Composer, ComposerConfig
from skillweave.compose.diagnostics import selection_report
from skillweave.core import IdentityEncoder, Skill, SkillStatus
from skillweave.core.interfaces import StateSpec
from skillweave.dynamics.collect import ExplorationSchedule, collect_activations
from skillweave.dynamics.initiation import InitiationModel
from skillweave.dynamics.outcome import MLPOutcomeModel, OutcomeConfig
from skillweave.dynamics.retrieval import RetrievalModel

SPEC = StateSpec(2, categorical={1: 3})


class GraspWorld(gym.Env):
    observation_space = gym.spaces.Box(0, 10, (2,))
    action_space = gym.spaces.Discrete(3)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.s = np.array([float(self.np_random.integers(0, 2)), 0.0])
        return self.s.copy(), {}

    def step(self, a):
        x, g = self.s
        if a == 0 and g == 0:
            self.s = np.array([x + 4, 2.0])  # the tempting wrong grasp
        elif a == 1 and g == 0:
            self.s = np.array([x + 3, 1.0])
        elif a == 2 and g == 1:
            self.s = np.array([10.0, 1.0])
        done = self.s[0] >= 10
        return self.s.copy(), float(done), bool(done), False, {"success": bool(done)}


class OneShot(Skill):
    def __init__(self, name: str, action: int) -> None:
        super().__init__(name, gym.spaces.Box(0, 10, (2,)), gym.spaces.Discrete(3))
        self.action = action

    def observe(self, s):
        return np.asarray(s, np.float32)

    def act(self, o):
        if self.action == 2 and o[1] == 2:
            self.finish(SkillStatus.FAILURE, "the grasp does not fit the peg")
        return self.action

    def can_start(self, s):
        return bool(s[1] == 0) if self.action < 2 else bool(s[1] != 0 and s[0] < 10)

    def termination(self, s):
        return 1.0


class Progress:
    def score(self, states):
        return np.clip(np.asarray(states)[:, 0] / 10.0, 0, 1)


def skills() -> list[Skill]:
    return [OneShot("grasp_wrong", 0), OneShot("grasp_right", 1), OneShot("insert", 2)]


@pytest.fixture(scope="module")
def learned():
    log, init = collect_activations(GraspWorld(), skills(), IdentityEncoder(), range(40),
                                    ExplorationSchedule(epsilon=1.0, max_activations=3))
    models = {"retrieval": {n: RetrievalModel(a, n_phases=1, k=4, spec=SPEC) for n, a in log.items()},
              "outcome": {}}
    for n, a in log.items():
        m = MLPOutcomeModel(SPEC, OutcomeConfig(epochs=400, ensemble=2, hidden=32, seed=1))
        m.fit(a)
        models["outcome"][n] = m
    return models, InitiationModel(init)


def composer(models, init, kind: str, lookahead: int) -> Composer:
    lib = skills()
    for s in lib:
        s.dynamics = models[kind][s.name]
    return Composer(lib, Progress(), IdentityEncoder(),
                    ComposerConfig(horizon=1, n_samples=8, lookahead=lookahead, lookahead_samples=4,
                                   max_activations=4, no_applicable="stop", fault_cooldown=None),
                    initiation=init)


@pytest.mark.parametrize("kind", ["retrieval", "outcome"])
def test_greedy_falls_into_the_trap_and_lookahead_does_not(learned, kind):
    log, init = learned
    seeds = range(100, 106)
    greedy = [composer(log, init, kind, 1).run(GraspWorld(), seed=s) for s in seeds]
    deep = [composer(log, init, kind, 2).run(GraspWorld(), seed=s) for s in seeds]
    assert not any(t.success for t in greedy)
    assert all(t.sequence[0] == "grasp_wrong" for t in greedy)
    assert all(t.success for t in deep)
    assert all(t.sequence == ["grasp_right", "insert"] for t in deep)
    d = deep[0].decisions[0]
    assert d.greedy_scores["grasp_wrong"] > d.greedy_scores["grasp_right"]  # what Eq. 10 alone would say
    assert d.scores["grasp_right"] > d.scores["grasp_wrong"]
    assert d.decide_ms > 0


def test_selection_report_agreement_and_calibration(learned):
    log, init = learned
    rep = selection_report(composer(log, init, "outcome", 2), GraspWorld(), range(200, 204))
    assert rep.decisions == 8 and rep.decision_agreement == 1.0
    assert rep.successes == 4
    cal = rep.per_skill["grasp_wrong"].summary()
    assert cal["probes"] == 4 and cal["observed_failure"] == 0.0
    assert cal["end_error"] < cal["copy_last_error"]
    # greedy agrees with one-skill true futures: its choice is right for what it can see
    rep1 = selection_report(composer(log, init, "retrieval", 1), GraspWorld(), range(200, 204))
    assert rep1.decision_agreement == 1.0 and rep1.successes == 0
    # the insert after a wrong grasp: observed to fail every time, and predicted to
    ins = rep1.per_skill["insert"].summary()
    assert ins["observed_failure"] == 1.0 and ins["predicted_failure"] > 0.9


def test_inspect_selection_prints_the_diagnostic(learned, tmp_path, capsys):
    from skillweave.cli import main

    models, init = learned
    c = composer(models, init, "outcome", 2)
    rep = selection_report(c, GraspWorld(), [300])
    (tmp_path / "r.json").write_text(__import__("json").dumps({"selection": rep.to_dict()}))
    c.run(GraspWorld(), seed=300).to_json(tmp_path / "t.json")
    assert main(["inspect", "selection", str(tmp_path / "r.json"), "--trace", str(tmp_path / "t.json")]) == 0
    out = capsys.readouterr().out
    assert "decision agreement 1.000" in out and "grasp_right" in out and "greedy" in out
    (tmp_path / "bad.json").write_text("{}")
    assert main(["inspect", "selection", str(tmp_path / "bad.json")]) == 2  # one error line, no traceback
    assert "no 'selection' block" in capsys.readouterr().err


def test_true_samples_average_a_stochastic_skills_true_future(learned):
    models, init = learned
    c = composer(models, init, "retrieval", 1)
    one = selection_report(c, GraspWorld(), [400])
    three = selection_report(c, GraspWorld(), [400], true_samples=3)
    # deterministic skills: the same agreement, three times the probes
    assert three.decision_agreement == one.decision_agreement
    assert three.per_skill["grasp_wrong"].probes == 3 * one.per_skill["grasp_wrong"].probes
    with pytest.raises(ValueError, match="true_samples"):
        selection_report(c, GraspWorld(), [400], true_samples=0)
