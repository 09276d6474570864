"""Goal-scorer terms and their combination: Eq. 10's G as a weighted mean of progress and other terms.

The composer scores predicted end states with one :class:`~skillweave.core.GoalScorer`. A user who also
wants a specification respected (ch. 4) scores with ``WeightedScorer([(gse, 1.0), (SpecificationTerm(...),
w)])``: the argmax then trades progress against how valid the way there is for the user type.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from skillweave.core.interfaces import GoalScorer
from skillweave.core.validation import InvalidInputError
from skillweave.scoring.adapters import ViewEnsembleScorer
from skillweave.specify.validity import PathValidity


class WeightedScorer(ViewEnsembleScorer):
    """G(s) = Σ_i w_i G_i(s) / Σ_i w_i over whole planning states (weights ≥ 0, positive sum), so a mean
    of scores in [0, 1] stays in [0, 1].

    Args:
        terms: ``(scorer, weight)`` pairs.
    """

    def __init__(self, terms: Sequence[tuple[GoalScorer, float]]) -> None:
        if not terms:
            raise InvalidInputError("WeightedScorer needs at least one (scorer, weight) term")
        super().__init__([(g, slice(None)) for g, _ in terms], [float(w) for _, w in terms])


class SpecificationTerm:
    """A goal-scorer term: p(valid) for a user type of the trajectory start → s → goal (a
    :class:`~skillweave.specify.validity.PathValidity` on single states), states (N, d) → (N,).

    The composer hands a scorer only the predicted *end* states, so this term judges the way through the
    end state; to judge a skill's whole predicted path, constrain its initiation with
    :class:`skillweave.skills.SpecificationGuard` instead.
    """

    def __init__(self, validity: PathValidity) -> None:
        self.validity = validity

    def score(self, states: np.ndarray) -> np.ndarray:
        s = np.asarray(states, np.float64)
        if s.ndim != 2:
            raise InvalidInputError(f"SpecificationTerm: states must have shape (N, d), got {s.shape}")
        return np.asarray(self.validity.proba_states(s), np.float64) if len(s) else np.zeros(0)
