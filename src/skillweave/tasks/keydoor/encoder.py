"""KeyDoor's planning state, its discrete dimensions, and the features its Goal Score Estimator reads.

The planning state is the environment's ``observation.state`` vector itself (:data:`STATE_DIM` dims);
every skill model predicts all of it. The Goal Score Estimator does not read it directly: it reads
:func:`progress_features` — the agent's Manhattan distances to key, door and goal, plus the three discrete
dims — computed from a planning state, real or predicted, by :func:`make_scorer`. Why (measured on design
layouts, never on the evaluation seeds):

- with five demonstrations, an estimator on the raw positions keys on the five layouts' coordinates and
  scores new layouts badly: with *true* futures, 92/100 episodes solved on positions + distances and
  100/100 on these six features;
- putting the distances into the state instead makes every skill model predict them, and a model's
  error there goes straight into the score (an outcome model's go_to_door end with the goal "0.09 away"
  scored 0.97 though key and door were untouched); positions are what the skills move, and are linear
  in the start state, so the models predict them well and the distances follow exactly.
"""

from __future__ import annotations

import numpy as np

from skillweave.core.interfaces import KeyEncoder, StateSpec
from skillweave.scoring.adapters import DecodedGoalScorer
from skillweave.scoring.gse import GoalScoreEstimator
from skillweave.tasks.keydoor.env import (
    AGENT,
    DOOR,
    DOOR_OPEN_DIM,
    GOAL,
    HELD,
    KEY,
    N_ROOMS,
    ROOM,
    STATE_DIM,
    STATE_KEY,
    KeyDoorConfig,
)

STATE_SPEC = StateSpec(STATE_DIM, (HELD, DOOR_OPEN_DIM), {ROOM: N_ROOMS})
N_PROGRESS_FEATURES = 6


def make_encoder() -> KeyEncoder:
    """Observation dict → planning state, shape (STATE_DIM,)."""
    return KeyEncoder(STATE_KEY)


def progress_features(states: np.ndarray, config: KeyDoorConfig | None = None) -> np.ndarray:
    """Planning states (N, STATE_DIM) → (N, 6): distances agent→key (0 unless the key lies on the floor),
    →door, →goal (Manhattan, in cells over width + height − 2), key held, door open, room."""
    cfg = config or KeyDoorConfig()
    s = np.asarray(states, np.float64)
    if s.ndim != 2 or s.shape[1] != STATE_DIM:
        raise ValueError(f"progress_features needs states of shape (N, {STATE_DIM}), got {s.shape}")
    cells = np.array([cfg.width - 1, cfg.height - 1], np.float64)
    norm = cfg.width + cfg.height - 2
    agent = s[:, AGENT] * cells
    dist = [np.abs(s[:, sl] * cells - agent).sum(1) / norm for sl in (KEY, DOOR, GOAL)]
    # the key's distance counts only while it lies on the floor: once held (it moves with the agent) or in
    # the lock its position carries nothing, and a model's noise there must not move the score
    off_floor = (s[:, HELD] > 0.5) | (s[:, DOOR_OPEN_DIM] > 0.5)
    dist[0] = np.where(off_floor, 0.0, dist[0])
    return np.column_stack([*dist, s[:, HELD], s[:, DOOR_OPEN_DIM], s[:, ROOM]])


def make_scorer(gse: GoalScoreEstimator, config: KeyDoorConfig | None = None) -> DecodedGoalScorer:
    """A goal scorer over planning states: ``gse`` (trained on :func:`progress_features` under the feature
    key ``observation.state``) applied to the features of each state."""
    return DecodedGoalScorer(gse, lambda s: progress_features(s, config), STATE_KEY)
