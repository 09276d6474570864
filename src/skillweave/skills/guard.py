"""A specification (ch. 4) as an initiation constraint: a skill may start only where the path its dynamics
predicts is valid for the user type (by the learned specification model, or by a CP-SAT rule envelope)."""

from __future__ import annotations

from typing import Any

import numpy as np

from skillweave.core.interfaces import StateEncoder
from skillweave.core.skill import Skill, SkillResult, SkillStatus
from skillweave.core.validation import InvalidInputError
from skillweave.specify.rules import RuleValidity
from skillweave.specify.validity import PathValidity


class SpecificationGuard(Skill):
    """Wraps a skill; I_ω becomes ``skill.can_start(s) and E[p(valid | predicted path)] ≥ threshold``.

    The predicted paths are the skill's own ``dynamics.sample`` from the current planning state (that state
    prepended), judged by a :class:`~skillweave.specify.validity.PathValidity`. Everything else (spaces,
    policy, termination, ``done``, dynamics, result) is the inner skill's.

    Args:
        skill: the wrapped skill (needs a ``dynamics`` model).
        validity: the adapter from planning-state paths to the specification model, or a CP-SAT rule
            envelope as a hard constraint (:class:`~skillweave.specify.rules.RuleValidity`: 1 or 0 per path;
            with ``threshold=1`` every predicted path must satisfy the rule).
        encoder: shared state → planning state (the composer's encoder).
        threshold: least mean validity over the samples.
        horizon / n_samples: the predicted paths' length and number.
        seed: seeds the path sampling, so the same state gives the same verdict.
    """

    def __init__(self, skill: Skill, validity: PathValidity | RuleValidity, encoder: StateEncoder,
                 threshold: float = 0.5, horizon: int = 10, n_samples: int = 8, seed: int = 0) -> None:
        if skill.dynamics is None:
            raise InvalidInputError(f"SpecificationGuard({skill.name!r}) needs the skill's dynamics to predict paths")
        super().__init__(skill.name, skill.observation_space, skill.action_space, skill.dynamics)
        self.inner, self.validity, self.encoder = skill, validity, encoder
        self.threshold, self.horizon, self.n_samples, self.seed = threshold, horizon, n_samples, seed
        self.last_validity: float | None = None  # of the last can_start (diagnostics)

    def path_validity(self, shared_state: Any) -> float:
        """Mean p(valid) of the skill's predicted paths from ``shared_state``."""
        s = np.asarray(self.encoder.encode(shared_state), np.float64).reshape(1, -1)
        paths = np.asarray(self.inner.dynamics.sample(s, self.horizon, self.n_samples,  # type: ignore[union-attr]
                                                      np.random.default_rng(self.seed)))[0]  # (S, n, d)
        full = np.concatenate([np.repeat(s[None], len(paths), 0), paths], axis=1)
        return float(np.mean(self.validity.proba_paths(full)))

    def can_start(self, shared_state: Any) -> bool:
        self.last_validity = None
        if not self.inner.can_start(shared_state):
            return False
        self.last_validity = self.path_validity(shared_state)
        return self.last_validity >= self.threshold

    # -- everything else is the inner skill's ------------------------------------------------------------
    def observe(self, shared_state: Any) -> Any:
        return self.inner.observe(shared_state)

    def act(self, observation: Any) -> Any:
        return self.inner.act(observation)

    def termination(self, shared_state: Any) -> float:
        return self.inner.termination(shared_state)

    def done(self, shared_state: Any) -> bool:
        return self.inner.done(shared_state)

    def on_selected(self, shared_state: Any, rng: np.random.Generator) -> None:
        super().on_selected(shared_state, rng)
        self.inner.on_selected(shared_state, rng)

    def step(self, shared_state: Any) -> Any:
        return self.inner.step(shared_state)

    def finish(self, status: SkillStatus, message: str = "", **info: Any) -> None:
        self.inner.finish(status, message, **info)

    def result(self) -> SkillResult:
        return self.inner.result()
