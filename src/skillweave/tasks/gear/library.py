"""The gear-assembly skill library (thesis §3.4.2): MP, DMP and CNN variants of pick-up, move and insert.

Every skill acts on the environment's joint-target action (7 joint targets + gripper). Initiation sets
and terminations read the joint state (finger positions tell whether the hub is held) and the gear and
peg pose estimates in the observation; the policies read only their own spaces (joints for MP/DMP, camera
images + joints for the CNN skills).

- MP: OMPL RRT-Connect in joint space for the free-space segments, straight joint-space segments for the
  approach/descend, the gripper scheduled per segment (:mod:`skillweave.tasks.gear.kinematics`), played by
  the library's :class:`~skillweave.skills.plan.PlanPlayingSkill`.
- DMP: the same sub-tasks as :class:`~skillweave.skills.dmp.DMPSkill` (``movement_primitives``) imitating
  the MP joint trajectories, on a :class:`~skillweave.skills.dmp.Route` through MP's contact segments.

Both get the same parts: the initiation set, a hold when planning fails, and the guards (a dropped gear,
the insert's guarded move).
- CNN: behaviour-cloned image policies (``skills.neural``) trained on the scripted demonstrations; their
  actions are Δ joint targets (``delta_to_env``) or Δ grip site (``cartesian_to_env``, via IK).

:func:`make_library` builds all nine, each behind the safety shield; :func:`composer_config` holds the
composer settings the gear reproduction uses (docs/gear-assembly.md says why each was chosen).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from skillweave.compose import Composer, ComposerConfig
from skillweave.compose.shield import SafetyShield, ShieldConfig
from skillweave.core.episode import STATE
from skillweave.core.interfaces import Dynamics
from skillweave.core.process import fix_threads, keep_freed_memory
from skillweave.core.skill import Skill
from skillweave.core.validation import InvalidInputError
from skillweave.skills.dmp import DMPConfig, DMPModel, DMPSkill, Route
from skillweave.skills.neural import NeuralPolicy, NeuralSkill
from skillweave.skills.plan import Guard, PlanningFailure, PlanPlayingSkill, Stop, join_segments
from skillweave.tasks.gear.env import GearAssemblyConfig, GearAssemblyEnv
from skillweave.tasks.gear.kinematics import SUBTASKS, GearKinematics, GearSkillConfig, plan_subtask
from skillweave.tasks.gear.metrics import finger_opening, gear_near_peg, holding, seated, subtask_success

METHODS = ("MP", "DMP", "CNN")
if TYPE_CHECKING:
    from skillweave.tasks.gear.models import GearModels

SKILL_NAMES = tuple(f"{m}_{t}" for t in SUBTASKS for m in METHODS)  # the library's (tie-break) order
DELTA = "action.delta"  # Δ joint targets + gripper: the label the demonstrations record
CART = "action.cartesian"  # Δ grip site (m) + gripper, derived from the Δ joint-target labels
# The CNN skills' action bounds: Δ joint targets (rad per tick) and the gripper command
CNN_ACTION_LOW = np.r_[np.full(7, -0.1), -1.0]
CNN_ACTION_HIGH = -CNN_ACTION_LOW
# The Cartesian insert's bounds: Δ grip site (m per tick; the scripted insert moves ≤ 4 mm + jitter) and gripper
CART_ACTION_LOW = np.r_[np.full(3, -0.01), -1.0]
CART_ACTION_HIGH = -CART_ACTION_LOW
CNN_STEP_CAPS = {"pick": 150, "move": 90, "insert": 50}  # insert: Table 2's caption
# The Panda's joint velocity limits (rad/s) the shield enforces
JOINT_SPEED = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)


@functools.cache
def shared_env(image_size: int, render: bool = True) -> GearAssemblyEnv:
    """One environment per process and image size (renderers are expensive to create). ``render=False``:
    no camera images (what MP and DMP skills alone need; rendering costs most of a step)."""
    return GearAssemblyEnv(GearAssemblyConfig(image_size=image_size, max_steps=1000, render=render))


@functools.cache
def shared_kinematics() -> tuple[GearKinematics, GearSkillConfig]:
    """One private kinematics/collision scene per process, with the default skill geometry."""
    return GearKinematics(GearSkillConfig().planner), GearSkillConfig()


def clear_shared() -> None:
    """Drop the process's environment, kinematics and loaded model sets (the next use builds fresh ones)."""
    from skillweave.tasks.gear.models import clear_loaded

    shared_env.cache_clear()
    shared_kinematics.cache_clear()
    clear_loaded()


def set_threads(n: int) -> None:
    """Fix torch's, OpenMP's and NumPy's BLAS threads to ``n`` (:func:`skillweave.core.process.fix_threads`):
    a float reduction's result can depend on how many threads share it; and keep freed memory in the heap
    (the CNNs' training would otherwise fault its buffers in again every step)."""
    fix_threads(n)
    keep_freed_memory()


# -- initiation sets and terminations --------------------------------------------------------------------
def initiation(task: str, cfg: GearSkillConfig) -> Callable[[dict[str, np.ndarray]], bool]:
    """I_ω of a sub-task: pick when the hub is not held; move when held away from the peg; insert when
    held near the peg."""
    if task == "pick":
        return lambda obs: not holding(obs, cfg) and not seated(obs)
    if task == "move":
        return lambda obs: holding(obs, cfg) and not gear_near_peg(obs) and not seated(obs)
    if task == "insert":
        return lambda obs: holding(obs, cfg) and gear_near_peg(obs) and not seated(obs)
    raise InvalidInputError(f"unknown sub-task {task!r}; use one of {SUBTASKS}")


def _joint_action_space() -> gym.spaces.Box:
    return gym.spaces.Box(-np.inf, np.inf, (8,), np.float64)


JOINT_DIMS = tuple(range(7))  # S_ω of the MP and DMP skills: the arm joints in the joint state


def _grip_now(obs: Mapping[str, np.ndarray]) -> float:
    return 1.0 if finger_opening(obs) < 0.035 else -1.0


def _hold(obs: Mapping[str, np.ndarray]) -> np.ndarray:
    """Where a skill whose planning failed holds: the current joints and gripper state."""
    return np.concatenate([_joints(obs), [_grip_now(obs)]])


class DropGuard(Guard):
    """Move / insert: losing the gear while carrying it ends the activation with FAILURE, hand opening,
    before the next command (the composer re-selects)."""

    def __init__(self, cfg: GearSkillConfig) -> None:
        self.cfg = cfg

    def __call__(self, skill: PlanPlayingSkill, shared_state: Any) -> Stop | None:
        if not holding(shared_state, self.cfg) and not seated(shared_state):
            return Stop(np.concatenate([_joints(shared_state), [-1.0]]), "the gear was dropped")
        return None


class GuardedInsert(Guard):
    """The insert is a guarded move: when the hand lags its command by more than ``guard_distance`` and has
    stopped descending (the gear is blocked), it stops and holds instead of forcing the wrist."""

    def __init__(self, kin: GearKinematics, cfg: GearSkillConfig) -> None:
        self.kin, self.cfg = kin, cfg
        self._z: list[float] = []

    def reset(self, skill: PlanPlayingSkill, shared_state: Any) -> None:
        self._z = []

    def __call__(self, skill: PlanPlayingSkill, shared_state: Any) -> Stop | None:
        i = skill.played
        if not 0 < i <= len(skill.plan):
            return None
        q = _joints(shared_state)
        here = self.kin.grip_pos(q)
        self._z.append(here[2])
        lag = np.linalg.norm(self.kin.grip_pos(skill.plan[i - 1, :7]) - here)
        stalled = len(self._z) > 3 and self._z[-4] - self._z[-1] < 0.001
        if lag > self.cfg.guard_distance and stalled:
            return Stop(np.concatenate([q, [1.0]]), f"guarded move stopped: blocked {lag * 1000:.1f} mm short")
        return None


def _segment_parts(task: str, kin: GearKinematics, cfg: GearSkillConfig) -> dict[str, Any]:
    """What the MP and DMP variants of a sub-task share: I_ω, the hold after a planning failure, the guards."""
    guards: list[Guard] = []
    if task in ("move", "insert"):
        guards.append(DropGuard(cfg))
    if task == "insert":
        guards.append(GuardedInsert(kin, cfg))
    return {"can_start": initiation(task, cfg), "hold": _hold, "guards": guards}


def mp_skill(name: str, task: str, kin: GearKinematics, cfg: GearSkillConfig,
             dynamics: Dynamics | None = None) -> PlanPlayingSkill:
    """The motion-planning variant of a sub-task: OMPL RRT-Connect for the free-space segment, then the
    straight contact segments, played as joint targets + gripper (8,). S_ω: the arm joints (7,). A planning
    failure at selection ends the activation with FAILURE (holding still for the one tick the composer runs);
    losing the gear ends move/insert with FAILURE; the insert is a guarded move."""
    parts = _segment_parts(task, kin, cfg)

    def planner(start: np.ndarray, obs: Any) -> np.ndarray:
        return join_segments(plan_subtask(kin, task, obs, cfg, use_planner=True))

    space = gym.spaces.Box(-np.inf, np.inf, (len(JOINT_DIMS),), np.float64)
    return PlanPlayingSkill(name, space, _joint_action_space(), STATE, JOINT_DIMS, None, parts["can_start"],
                            dynamics, planner=planner, hold=parts["hold"], guards=parts["guards"])


def dmp_skill(name: str, task: str, kin: GearKinematics, cfg: GearSkillConfig, model: DMPModel,
              dynamics: Dynamics | None = None) -> DMPSkill:
    """The DMP variant of a sub-task: the DMP, imitating MP trajectories, generalises the sub-task's first
    (free-space) motion to the current joints and the IK goal MP would plan to; the contact segments that
    follow (descend, close, lift) are MP's straight segments. Failures and guards as :func:`mp_skill`."""
    parts = _segment_parts(task, kin, cfg)

    def route(obs: Any) -> Route:
        (first, grip), *rest = plan_subtask(kin, task, obs, cfg, use_planner=False)
        return Route(goal=first[-1], command=grip, then=join_segments(rest) if rest else None)

    return DMPSkill(name, model, state_key=STATE, dims=JOINT_DIMS, can_start=parts["can_start"], dynamics=dynamics,
                    route=route, action_space=_joint_action_space(), hold=parts["hold"], guards=parts["guards"])


def cnn_termination(task: str, cfg: GearSkillConfig) -> Callable[[Any], float]:
    """β_ω of the CNN skills: the sub-task goal reached (insert: seated)."""
    return lambda obs: 1.0 if subtask_success(task, obs, cfg) else 0.0


def delta_to_env(action: np.ndarray, obs: dict[str, np.ndarray]) -> np.ndarray:
    """CNN action (Δ joint targets (7), gripper (1)) → environment action (absolute targets + gripper)."""
    q = np.asarray(obs[STATE][:7], dtype=np.float64)
    return np.concatenate([q + action[:7], [np.clip(action[7], -1, 1)]])


def cartesian_labels(kin: GearKinematics, states: np.ndarray, deltas: np.ndarray) -> np.ndarray:
    """Grip-site displacement (m) of Δ joint-target labels, + gripper: (T, 16), (T, 8) → (T, 4).

    The scripted insert moves the grip site by a Cartesian step and takes the joints from IK; this
    recovers that step, so a policy can imitate it directly rather than its joint-space image.
    """
    states, deltas = np.asarray(states, np.float64), np.asarray(deltas, np.float64)
    out = np.empty((len(states), 4))
    for i, (s, d) in enumerate(zip(states, deltas, strict=True)):
        q = s[:7]
        out[i, :3] = kin.grip_pos(q + d[:7]) - kin.grip_pos(q)
        out[i, 3] = d[7]
    return out


def cartesian_to_env(kin: GearKinematics) -> Callable[[np.ndarray, dict[str, np.ndarray]], np.ndarray]:
    """Map a Cartesian CNN action (Δ grip site (3) m, gripper (1)) → environment action via IK.

    The gripper keeps pointing down (R_DOWN), as in the scripted insert; where IK fails the arm holds.
    """

    def to_env(action: np.ndarray, obs: dict[str, np.ndarray]) -> np.ndarray:
        q = np.asarray(obs[STATE][:7], dtype=np.float64)
        try:
            q_next = kin.ik(kin.grip_pos(q) + np.asarray(action[:3], np.float64), q)
        except PlanningFailure:
            q_next = q
        return np.concatenate([q_next, [np.clip(action[3], -1, 1)]])

    return to_env



def cnn_action(policy: NeuralPolicy, kin: GearKinematics) -> tuple[Callable[..., np.ndarray], np.ndarray, np.ndarray]:
    """(to_env, low, high) of a CNN policy, by the action it was trained on (Δ joints or Δ grip site)."""
    if policy.config.action_key == CART:
        return cartesian_to_env(kin), CART_ACTION_LOW, CART_ACTION_HIGH
    return delta_to_env, CNN_ACTION_LOW, CNN_ACTION_HIGH


def fit_dmps(references: list[dict[str, np.ndarray]], n_weights: int = 15, dt: float = 0.05) -> dict[str, DMPModel]:
    """One DMP per sub-task imitating the MP trajectories ``references[i][task]`` (K, 7); its execution
    time is the median reference length (``dt`` per control tick)."""
    out = {}
    for t in SUBTASKS:
        trajs = [r[t] for r in references if t in r]
        if not trajs:
            raise InvalidInputError(f"no MP reference trajectory of sub-task {t!r} to fit its DMP on")
        T = int(np.median([len(x) for x in trajs]))
        dmp = DMPModel(7, DMPConfig(execution_time=(T - 1) * dt, dt=dt, n_weights_per_dim=n_weights))
        dmp.fit(trajs)
        out[t] = dmp
    return out


def make_library(models: GearModels, env: GearAssemblyEnv, insert_head: str = "small",
                 with_dynamics: bool = True) -> dict[str, Skill]:
    """All nine skills (MP/DMP/CNN × pick/move/insert) in :data:`SKILL_NAMES` order, each behind the safety
    shield (joint limits with a margin, the Panda's joint speeds), keyed by name.

    Args:
        models: the trained models (:func:`skillweave.tasks.gear.models.load_models`).
        env: the environment the skills act in (its joint limits and control rate set the shield).
        insert_head: which trained CNN insert head the ``CNN_insert`` skill runs (Table 1).
        with_dynamics: give each skill its learned outcome model (off while those models are collected).
    """
    kin, scfg = shared_kinematics()
    dyn: Mapping[str, Dynamics] = models.dynamics if with_dynamics else {}
    shield = ShieldConfig(tuple(env.joint_low), tuple(env.joint_high), JOINT_SPEED, dt=1.0 / env.config.control_hz)
    lib: dict[str, Skill] = {}
    for t in SUBTASKS:
        lib[f"MP_{t}"] = mp_skill(f"MP_{t}", t, kin, scfg, dynamics=dyn.get(f"MP_{t}"))
        lib[f"DMP_{t}"] = dmp_skill(f"DMP_{t}", t, kin, scfg, models.dmp[t], dynamics=dyn.get(f"DMP_{t}"))
        pol = models.cnn_heads.get(insert_head, models.cnn[t]) if t == "insert" else models.cnn[t]
        to_env, low, high = cnn_action(pol, kin)
        lib[f"CNN_{t}"] = NeuralSkill(f"CNN_{t}", pol, action_low=low, action_high=high, to_env=to_env,
                                      can_start=initiation(t, scfg), termination=cnn_termination(t, scfg),
                                      max_steps=CNN_STEP_CAPS[t], dynamics=dyn.get(f"CNN_{t}"))
    return {n: SafetyShield(s, shield, _joints) for n, s in lib.items()}


def _joints(obs: Mapping[str, np.ndarray]) -> np.ndarray:
    return np.asarray(obs[STATE][:7], np.float64)


def composer_config(**overrides: Any) -> ComposerConfig:
    """The composer settings of the gear reproduction (docs/gear-assembly.md): n = 10, S = 10 (a multiple of
    the retrieval models' k = 5, so every retrieved neighbour weighs the same), 12 activations, a skill that
    failed sits out the rest of the episode, MP and DMP pick/move within 0.01 count as tied (listed first:
    MP), a 3-skill lookahead drawing all 5 neighbours per inner level with a 0.9 discount per activation."""
    base = ComposerConfig(horizon=10, n_samples=10, max_activations=12, max_steps_per_activation=200,
                          no_applicable="stop", fault_cooldown=None, tie_tolerance=0.01, lookahead=3,
                          lookahead_samples=5, lookahead_discount=0.9)
    return dataclasses.replace(base, **overrides)


def make_composer(library: Mapping[str, Skill], models: GearModels, config: ComposerConfig) -> Composer:
    """π_Ω over ``library`` with the models' planning-state encoder, goal scorer and initiation model."""
    return Composer(list(library.values()), models.gse, models.encoder, config, initiation=models.initiation)
