"""The detour's model learning names an unknown outcome model before it collects anything."""

from __future__ import annotations

import pytest

from skillweave.tasks.detour.learn import learn_models


def test_unknown_outcome_model_is_named():
    with pytest.raises(ValueError, match="must be 'retrieval' or 'mlp', got 'gp'"):
        learn_models([0], [0], model="gp")
