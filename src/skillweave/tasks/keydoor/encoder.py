"""KeyDoor's planning state and the columns its Goal Score Estimator reads.

The planning state is the environment's ``observation.state`` vector itself (:data:`STATE_DIM` dims).
Skill models predict all of it; the Goal Score Estimator reads only :data:`PROGRESS_COLUMNS` — the
distances to key, door and goal and the three discrete dims — because with five demonstrations an
estimator that also sees absolute coordinates keys on the five layouts' positions and scores unseen
layouts' states badly (with true futures: 92/100 episodes solved on all 14 dims, 100/100 on these 6).
"""

from __future__ import annotations

import numpy as np

from skillweave.core.interfaces import KeyEncoder
from skillweave.tasks.keydoor.env import DOOR_OPEN_DIM, HELD, N_ROOMS, ROOM, STATE_DIM, STATE_KEY, TO_KEY

PROGRESS_COLUMNS = np.arange(TO_KEY, STATE_DIM)  # dist key, dist door, dist goal, held, open, room
BINARY_DIMS = (HELD, DOOR_OPEN_DIM)
CATEGORICAL_DIMS = {ROOM: N_ROOMS}


def make_encoder() -> KeyEncoder:
    """Observation dict → planning state, shape (STATE_DIM,)."""
    return KeyEncoder(STATE_KEY)
