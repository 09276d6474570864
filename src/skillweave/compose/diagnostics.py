"""Selection diagnostic: does the composer choose what it would choose if it knew the true futures?

At every decision of a composed episode the environment is cloned and every applicable skill is really run
from the same state; the goal scorer's value of where each really ends gives the *choice under true
futures*. Reported:

- **decision agreement**: the fraction of decisions whose choice under the learned models is a choice under
  true futures: its true value is within ``ComposerConfig.tie_tolerance`` of the best true value (skills
  whose true futures tie — an MP and a DMP imitating it — are equally right). With ``depth`` > 1 the true
  value is the best of ``depth`` really executed skills with the composer's discount, mirroring
  ``ComposerConfig.lookahead``;
- **outcome calibration** per skill: the predicted failure probability (outcome models) against the failure
  rate observed in the true runs;
- **end-state error** per skill: distance of the mean predicted end state to the true end state, beside the
  distance of the start state (copy-last: "predict no change").

Cloning uses the environment's own ``snapshot()`` / ``restore(snap)`` where it has them (MuJoCo envs here;
skills holding a reference to the env keep working because the env object stays the same), else
``copy.deepcopy`` of the environment together with the skill (the skill's dynamics and the scorer are
shared, not copied).
"""

from __future__ import annotations

import copy
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from skillweave.compose.composer import Composer, run_activation
from skillweave.core.skill import Skill, SkillStatus


@dataclass
class SkillCalibration:
    """Per skill: how often it was probed, predicted vs observed failure rate, end-state errors."""

    probes: int = 0
    predicted_failure: list[float] = field(default_factory=list)
    observed_failure: list[float] = field(default_factory=list)
    end_error: list[float] = field(default_factory=list)
    copy_last_error: list[float] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        def mean(x: list[float]) -> float | None:
            return float(np.mean(x)) if x else None

        return {"probes": self.probes, "predicted_failure": mean(self.predicted_failure),
                "observed_failure": mean(self.observed_failure), "end_error": mean(self.end_error),
                "copy_last_error": mean(self.copy_last_error)}


@dataclass
class SelectionReport:
    """Result of :func:`selection_report`."""

    decisions: int = 0
    agreements: int = 0
    successes: int = 0
    episodes: int = 0
    per_skill: dict[str, SkillCalibration] = field(default_factory=dict)
    disagreements: list[dict[str, Any]] = field(default_factory=list)

    @property
    def decision_agreement(self) -> float:
        return self.agreements / self.decisions if self.decisions else float("nan")

    def to_dict(self) -> dict[str, Any]:
        return {"decision_agreement": self.decision_agreement, "decisions": self.decisions,
                "episodes": self.episodes, "composed_success_rate": self.successes / max(self.episodes, 1),
                "per_skill": {n: c.summary() for n, c in self.per_skill.items()},
                "disagreements": self.disagreements[:20]}


class _Clone:
    """A restorable copy of an environment's state, by ``snapshot``/``restore`` or by deep copy."""

    def __init__(self, env: Any) -> None:
        self.env = env
        base = getattr(env, "unwrapped", env)
        self.native = hasattr(base, "snapshot") and hasattr(base, "restore")
        self.base = base
        self.snap = base.snapshot() if self.native else None

    def probe(self, skill: Skill) -> tuple[Any, Skill]:
        """An environment in the saved state and the skill to run in it."""
        if self.native:
            self.base.restore(self.snap)
            return self.env, skill
        memo: dict[int, Any] = {}
        if skill.dynamics is not None:
            memo[id(skill.dynamics)] = skill.dynamics
        env = copy.deepcopy(self.env, memo)
        return env, copy.deepcopy(skill, memo)

    def back(self) -> None:
        if self.native:
            self.base.restore(self.snap)


def _true_value(composer: Composer, clone_env: Any, obs: Any, depth: int, last: str | None, rng_seed: int,
                max_steps: int) -> float:
    """max(G(s), best over skills of the true value after really running them), ``depth`` skills deep."""
    g = float(composer.scorer.score(composer.encode(obs)[None])[0])
    if depth == 0:
        return g
    best, gamma = g, composer.config.lookahead_discount
    clone = _Clone(clone_env)
    for s in composer.skills:
        if s.name == last or not s.can_start(obs):
            continue
        env, sk = clone.probe(s)
        o, *_ = run_activation(sk, env, obs, np.random.default_rng(rng_seed), max_steps)
        best = max(best, gamma * _true_value(composer, env, o, depth - 1, s.name, rng_seed, max_steps))
    clone.back()
    return best


def selection_report(
    composer: Composer,
    env: Any,
    seeds: Iterable[int],
    depth: int | None = None,
    true_samples: int = 1,
) -> SelectionReport:
    """Run composed episodes (:meth:`Composer.run`) on ``seeds`` and compare every decision with the choice
    under true futures.

    Args:
        depth: skills looked ahead in the true futures (default: the composer's ``lookahead``).
        true_samples: real runs of each skill per decision, averaged (a stochastic skill's true future is a
            distribution, and the composer scores its expectation; 1 suits deterministic skills).
    """
    if true_samples < 1:
        raise ValueError(f"true_samples must be >= 1, got {true_samples}")
    cfg = composer.config
    depth = depth or cfg.lookahead
    cap = cfg.max_steps_per_activation
    rep = SelectionReport()
    names = [s.name for s in composer.skills]

    def observe(dec: Any, env_now: Any, obs: Any, seed: int, k: int) -> None:
        clone = _Clone(env_now)
        true: dict[str, float] = {}
        for s in composer.skills:
            if not dec.applicable.get(s.name):
                continue
            cal = rep.per_skill.setdefault(s.name, SkillCalibration())
            values = []
            for j in range(true_samples):
                probe_env, sk = clone.probe(s)
                o, *_ = run_activation(sk, probe_env, obs, np.random.default_rng(10_000 + seed + 7919 * j), cap)
                res = sk.result()
                end = composer.encode(o)
                cal.probes += 1
                cal.observed_failure.append(float(res.status in (SkillStatus.FAILURE, SkillStatus.VIOLATION)))
                if s.name in dec.failure:
                    cal.predicted_failure.append(dec.failure[s.name])
                if s.name in dec.predicted:
                    cal.end_error.append(float(np.linalg.norm(dec.predicted[s.name][:, -1].mean(0) - end)))
                    cal.copy_last_error.append(float(np.linalg.norm(dec.state - end)))
                v = _true_value(composer, probe_env, o, depth - 1, s.name, seed, cap)
                values.append(v if depth == 1 else cfg.lookahead_discount * v)
            true[s.name] = float(np.mean(values))
        clone.back()
        valid = {n: v for n, v in true.items() if dec.scores.get(n) is not None}
        if not valid:
            return
        best = max(valid.values())
        true_choice = next(n for n in names if n in valid and valid[n] >= best - cfg.tie_tolerance)
        rep.decisions += 1
        if dec.chosen in valid and valid[dec.chosen] >= best - cfg.tie_tolerance:
            rep.agreements += 1
        else:
            rep.disagreements.append({"seed": seed, "decision": k, "chosen": dec.chosen, "true_choice": true_choice,
                                      "true": valid, "predicted": {n: dec.scores[n] for n in valid}})

    for seed in seeds:
        seed = int(seed)
        trace = composer.run(env, seed=seed,
                             observer=lambda dec, e, o, k, seed=seed: observe(dec, e, o, seed, k))
        rep.episodes += 1
        rep.successes += bool(trace.success)
    return rep


def progress_per_activation(trace: Any, scorer: Any) -> np.ndarray:
    """G(after) − G(before) of every executed activation of a :class:`~skillweave.compose.Trace`: (K,)."""
    pairs = [(d.state, d.outcome.state_after) for d in trace.decisions if d.outcome is not None]
    if not pairs:
        return np.zeros(0)
    g = np.asarray(scorer.score(np.array([p for pair in pairs for p in pair], np.float64)), np.float64)
    return g[1::2] - g[0::2]


def wasted_activations(trace: Any, scorer: Any, tolerance: float = 1e-3, repeats: bool = False) -> int:
    """Activations of a trace that did not raise the goal score by more than ``tolerance`` (the final,
    goal-reaching one always counts as progress). With ``repeats``, an activation that re-selects the skill
    whose activation just before it ended without success (failure, violation or timeout) counts as wasted
    too, whatever its score."""
    rise = progress_per_activation(trace, scorer)
    wasted = rise <= tolerance
    if repeats:
        done = [d for d in trace.decisions if d.outcome is not None]
        for i in range(1, len(done)):
            if done[i].chosen == done[i - 1].chosen and done[i - 1].outcome.status != SkillStatus.SUCCESS.value:
                wasted[i] = True
    if trace.success and len(rise):
        wasted[-1] = False
    return int(wasted.sum())


def repeated_stalls(trace: Any, scorer: Any, tolerance: float = 1e-3) -> int:
    """Activations that re-select the skill whose previous activation in the episode was wasted (did not raise
    the goal score by more than ``tolerance``): the repetition that progress-aware selection is meant to stop."""
    ran = [d.chosen for d in trace.decisions if d.outcome is not None]
    rise = progress_per_activation(trace, scorer)
    stalled: set[str] = set()
    n = 0
    for name, r in zip(ran, rise):
        n += name in stalled
        if r <= tolerance:
            stalled.add(name)
        else:
            stalled.discard(name)
    return n
