"""The 2-D navigation task of thesis ch. 5 (env: ``skillweave.envs.navigation2d``): what LfII needs to know
about it — which state the policy reads and which the nodes live in — and Algorithm 1's settings for it.
Shared by the LfII reproduction and the app, so a person at the keyboard meets the same method."""

from __future__ import annotations

import numpy as np

from skillweave.interact.interventions import InterventionConfig
from skillweave.interact.lfii import LfiiConfig, StateMaps
from skillweave.interact.nodes import NodeConfig
from skillweave.interact.policy import GPPolicyConfig


def _policy_input(obs: np.ndarray) -> np.ndarray:
    """(x, y, n_visited): location alone is ambiguous at a target (arriving vs leaving)."""
    return obs[:, :3]


def _node_state(obs: np.ndarray) -> np.ndarray:
    """Nodes live in location space, where the regions of interest are."""
    return obs[:, :2]


MAPS = StateMaps(policy_input=_policy_input, node_state=_node_state)


def lfii_config(n_demos: int = 12) -> LfiiConfig:
    """Algorithm 1 on this task (n_demos = 12 as in Tables 8–9); M, e_r and the gain were chosen on seeds 0–7."""
    return LfiiConfig(
        n_initial=2,
        n_demos=n_demos,
        max_steps=400,
        intervention=InterventionConfig(window=10, threshold=0.02, magnitude=1.5, gain=0.25),
        # Input (x, y, n_visited): RBF(lengthscale 1) on the location × δ on the visited count.
        policy=GPPolicyConfig(lengthscale=1.0, context_dims=1),
        nodes=NodeConfig(stride=3),
    )
