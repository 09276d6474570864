"""Algorithm 1 (learning from inverse intervention): demonstrations, robot interventions, nodes, policy.

Independent of the state space: the loop only needs a Gymnasium env whose actions are displacements, a
:class:`~skillweave.interact.demonstrators.Demonstrator`, and :class:`StateMaps` saying what the policy
reads and in which space nodes live (the 2-D task: location + visited count / location; the camera task:
a VAE latent, ``interact.latent``). Observations are arrays or dicts of arrays (e.g. image + proprioception);
a demonstration stores them stacked per key. Learned maps refit themselves after each demonstration
(``StateMaps.refit``); the nodes are then rebuilt from every demonstration in the new space.

    1–3  initial demonstrations (no interventions) → nodes → policy π
    4    for each further demonstration:
    6–13   every step: π(o) vs Π(o) alignment over the last k steps; intervene when it is good (Δπ ≤ e_r);
           intervened steps go to D_I
    14–16  update nodes with the demonstration; refit π on D \\ D_I
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from skillweave.core.validation import InvalidInputError
from skillweave.interact.demonstrators import Demonstrator
from skillweave.interact.interventions import InterventionConfig, InterventionController, Strategy, fit_floor
from skillweave.interact.nodes import NodeConfig, NodeSet
from skillweave.interact.policy import GPPolicy, GPPolicyConfig

Observations = Any
"""A batch of observations: an array (T, d_obs), or a dict of arrays with a leading axis T per key."""


def stack_observations(frames: Sequence[Any]) -> Observations:
    """One observation per step (arrays, or dicts of arrays) → a batch with a leading step axis."""
    if frames and isinstance(frames[0], dict):
        return {k: np.stack([np.asarray(f[k]) for f in frames]) for k in frames[0]}
    return np.asarray(frames)


def take_observations(obs: Observations, index: Any) -> Observations:
    """``obs[index]`` along the step axis, for an array or per key of a dict."""
    if isinstance(obs, dict):
        return {k: v[index] for k, v in obs.items()}
    return obs[index]


def n_observations(obs: Observations) -> int:
    """Length T of a batch of observations."""
    if isinstance(obs, dict):
        return len(next(iter(obs.values())))
    return len(obs)


def _batch_of_one(obs: Any) -> Observations:
    if isinstance(obs, dict):
        return {k: np.asarray(v)[None] for k, v in obs.items()}
    return obs[None]


@dataclass(frozen=True)
class StateMaps:
    """How observations feed the policy and the nodes.

    Args:
        policy_input: observations (T, …) -> policy inputs (T, d_in).
        node_state: observations (T, …) -> node-space states (T, d).
        refit: for learned maps, called with every demonstration so far after each one from the
            ``n_initial``-th on (before nodes and π are updated); returns True when the maps changed, so
            that nodes and π are recomputed in the new space. None: fixed maps.
    """

    policy_input: Callable[[Observations], np.ndarray]
    node_state: Callable[[Observations], np.ndarray]
    refit: Callable[[Sequence[Demonstration]], bool] | None = None


@dataclass(frozen=True)
class LfiiConfig:
    """Args:
    strategy: intervention strategy for demonstrations after the initial ones.
    n_initial: demonstrations without interventions that initialise nodes and π (Algorithm 1, line 1).
    n_demos: total demonstrations N.
    max_steps: cap on one demonstration's length.
    intervention, policy, nodes: component configs.
    """

    strategy: Strategy = Strategy.CONDITIONAL_LFII
    n_initial: int = 2
    n_demos: int = 12
    max_steps: int = 400
    intervention: InterventionConfig = field(default_factory=InterventionConfig)
    policy: GPPolicyConfig = field(default_factory=GPPolicyConfig)
    nodes: NodeConfig = field(default_factory=NodeConfig)

    def __post_init__(self) -> None:
        if not 1 <= self.n_initial <= self.n_demos:
            raise InvalidInputError(f"need 1 <= n_initial <= n_demos, got {self.n_initial}, {self.n_demos}")


@dataclass
class Demonstration:
    """One recorded demonstration.

    Args:
        observations: shape (T + 1, d_obs), including the final observation (dict observations: a dict of
            arrays (T + 1, …) per key).
        demo_actions: the demonstrator's commands Π(o_t), shape (T, d_a).
        executed: what was executed (pushed steps differ), shape (T, d_a).
        intervened: shape (T,), True for steps in D_I.
        success: the env reported success.
        alignment: Δπ at each step (nan while the window fills or π is not consulted), shape (T,).
    """

    observations: Observations
    demo_actions: np.ndarray
    executed: np.ndarray
    intervened: np.ndarray
    success: bool
    alignment: np.ndarray

    def __len__(self) -> int:
        return int(self.demo_actions.shape[0])


def record_demonstration(
    env: gym.Env,
    demonstrator: Demonstrator,
    policy: GPPolicy,
    maps: StateMaps,
    controller: InterventionController,
    rng: np.random.Generator,
    seed: int,
    max_steps: int,
) -> Demonstration:
    """Run one demonstration with the robot possibly intervening (Algorithm 1, lines 5–13)."""
    obs, _ = env.reset(seed=seed)
    controller.reset()
    consult = controller.strategy in (Strategy.CONDITIONAL_RANDOM, Strategy.CONDITIONAL_LFII)
    observations, commands, executed, flags, align = [obs], [], [], [], []
    success = False
    for _ in range(max_steps):
        demo_action = demonstrator.act(obs, rng)
        if consult:
            pi_action = policy.act(maps.policy_input(_batch_of_one(obs))[0])
        else:
            pi_action = np.zeros_like(demo_action)  # the baselines never look at π
        align.append(controller.alignment() if consult else np.nan)
        action, pushed = controller.step(pi_action, demo_action)
        obs, _, terminated, truncated, info = env.step(action)
        observations.append(obs)
        commands.append(demo_action)
        executed.append(action)
        flags.append(pushed)
        if terminated or truncated:
            success = bool(info.get("success", terminated))
            break
    return Demonstration(
        observations=stack_observations(observations),
        demo_actions=np.asarray(commands),
        executed=np.asarray(executed),
        intervened=np.asarray(flags, dtype=bool),
        success=success,
        alignment=np.asarray(align, dtype=np.float64),
    )


def training_set(demos: list[Demonstration], maps: StateMaps) -> tuple[np.ndarray, np.ndarray]:
    """D \\ D_I as (inputs (n, d_in), actions (n, d_a)): the demonstrator's commands at unpushed steps."""
    xs, ys = [], []
    for d in demos:
        keep = ~d.intervened
        xs.append(maps.policy_input(take_observations(d.observations, np.flatnonzero(keep))))
        ys.append(d.demo_actions[keep])
    return np.concatenate(xs), np.concatenate(ys)


@dataclass
class LfiiResult:
    """Output of Algorithm 1: the dataset D, the policy π and the nodes V."""

    demos: list[Demonstration]
    policy: GPPolicy
    nodes: NodeSet


def run_lfii(
    env: gym.Env,
    demonstrator: Demonstrator,
    maps: StateMaps,
    config: LfiiConfig,
    rng: np.random.Generator,
) -> LfiiResult:
    """Algorithm 1. Demonstration i resets the env with a seed drawn from ``rng``."""
    policy = GPPolicy(config.policy)
    plain = InterventionController(Strategy.NONE, config.intervention, rng)
    active = InterventionController(config.strategy, config.intervention, rng)
    demos: list[Demonstration] = []
    nodes: NodeSet | None = None
    for i in range(config.n_demos):
        seed = int(rng.integers(2**31))
        controller = plain if i < config.n_initial else active
        demo = record_demonstration(env, demonstrator, policy, maps, controller, rng, seed, config.max_steps)
        demos.append(demo)
        changed = maps.refit(demos) if maps.refit is not None and i + 1 >= config.n_initial else False
        if i + 1 == config.n_initial or (changed and nodes is not None):
            nodes = NodeSet.from_demonstrations([maps.node_state(d.observations) for d in demos], config.nodes)
        elif nodes is not None:
            nodes.update(maps.node_state(demo.observations))
        if i + 1 >= config.n_initial:
            x, y = training_set(demos, maps)
            policy.fit(x, y)
            active.fit_floor = fit_floor(policy.predict(x), y)
    assert nodes is not None
    return LfiiResult(demos=demos, policy=policy, nodes=nodes)
