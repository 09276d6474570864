"""The concrete gear-assembly skills (thesis §3.4.2): MP, DMP and CNN variants of pick-up, move and insert.

Every skill acts on the environment's joint-target action (7 joint targets + gripper). Initiation sets
and terminations read the joint state (finger positions tell whether the hub is held) and the gear and
peg pose estimates in the observation; the policies read only their own spaces (joints for MP/DMP, camera
images + joints for the CNN skills).

- MP: OMPL RRT-Connect in joint space for the free-space segments, straight joint-space segments for the
  approach/descend, the gripper scheduled per segment. The pick-up targets the tray's nominal gear
  position (a funnel grasp, see ``envs/gear_assembly.py``); the insert goes open-loop to the nominal pose.
- DMP: the same sub-tasks as DMPs (``movement_primitives``) imitating the MP joint trajectories.
- CNN: behaviour-cloned image policies (``skills.neural``) trained on scripted teleoperation-like demos;
  their actions are Δ joint targets (``delta_to_env``) or Δ grip site (``cartesian_to_env``, via IK).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: it fixes the GL backend then
import mujoco

from skillweave.core.episode import STATE
from skillweave.core.interfaces import Dynamics
from skillweave.core.skill import Skill, SkillStatus
from skillweave.core.validation import InvalidInputError
from skillweave.envs.gear_assembly import (
    GEAR_NOMINAL_XY,
    PEG_TOP_ABOVE_PLATE,
    PLATE_HALF,
    SEATED_LATERAL,
    SEATED_TOL,
    TABLE_Z,
    scene_xml,
)
from skillweave.skills.dmp import DMPModel
from skillweave.skills.motion_planning import (
    CollisionChecker,
    JointSpacePlanner,
    PlannerConfig,
    PlanningFailure,
    densify,
    solve_ik,
)

# Gripper pointing down, fingers closing along world y (the hub is funnelled along y, kept along x).
R_DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
GRASP_DZ = 0.021  # grip site above the gear's base when the pads hold the hub
SUBTASKS = ("pick", "move", "insert")


@dataclass(frozen=True)
class GearSkillConfig:
    """Geometry and timing shared by the gear skills.

    Args:
        planner: RRT-Connect settings.
        approach_height: pre-grasp height of the grip site above the grasp pose (m).
        lift_height: grip site height above the table after the pick-up (m).
        pre_insert_clearance: gap between gear base and peg tip at the end of the move (m).
        tray_capture: the pick-up targets the tray centre unless the gear is seen farther than this
            from it (e.g. dropped), then it targets the seen position (m).
        cartesian_step: grip-site step (m) per control tick on the straight descend/lift segments.
        close_steps / settle_steps: control ticks spent closing the gripper / holding at the end.
        guard_distance: hand lag (m) behind the command at which the insert's guarded move stops.
        hold_min / hold_max: finger opening (m, per finger) that means the hub is held.
    """

    planner: PlannerConfig = field(default_factory=PlannerConfig)
    approach_height: float = 0.08
    lift_height: float = 0.16
    pre_insert_clearance: float = 0.012
    tray_capture: float = 0.03
    cartesian_step: float = 0.006
    close_steps: int = 10
    settle_steps: int = 12
    guard_distance: float = 0.0025
    hold_min: float = 0.004
    hold_max: float = 0.030


def finger_opening(obs: dict[str, np.ndarray]) -> float:
    """Mean per-finger opening (m) from the joint state."""
    s = np.asarray(obs[STATE], dtype=np.float64)
    return 0.5 * (s[14] - s[15])


def holding(obs: dict[str, np.ndarray], cfg: GearSkillConfig | None = None) -> bool:
    """Whether the hub is held: the fingers stopped at the hub's width and the gear is off the table."""
    cfg = cfg or GearSkillConfig()
    w = finger_opening(obs)
    return bool(cfg.hold_min < w < cfg.hold_max and obs["gear_pose"][2] > TABLE_Z + 0.01)


def gear_near_peg(obs: dict[str, np.ndarray], radius: float = 0.03, height: float = 0.06) -> bool:
    """The gear is within ``radius`` of the peg axis and less than ``height`` above the peg tip."""
    g, p = np.asarray(obs["gear_pose"][:3]), np.asarray(obs["peg_pose"][:3])
    return bool(np.linalg.norm(g[:2] - p[:2]) < radius and g[2] - p[2] < height)


def seated(obs: dict[str, np.ndarray]) -> bool:
    """The gear is low on the peg (the environment's success test, from the pose estimates)."""
    g, p = np.asarray(obs["gear_pose"][:3]), np.asarray(obs["peg_pose"][:3])
    plate_top = p[2] - PEG_TOP_ABOVE_PLATE
    return bool(np.linalg.norm(g[:2] - p[:2]) < SEATED_LATERAL and g[2] < plate_top + SEATED_TOL)


class GearKinematics:
    """Kinematics, IK and collision checking on a private copy of the scene, synced from observations."""

    def __init__(self, planner: PlannerConfig | None = None) -> None:
        self.model = mujoco.MjModel.from_xml_string(scene_xml())
        m = self.model
        self.data = mujoco.MjData(m)
        self.arm_qpos = np.array([m.jnt_qposadr[m.joint(f"robot0_joint{i + 1}").id] for i in range(7)])
        self.arm_dof = np.array([m.jnt_dofadr[m.joint(f"robot0_joint{i + 1}").id] for i in range(7)])
        self.fingers = np.array([m.jnt_qposadr[m.joint(f"gripper0_finger_joint{i}").id] for i in (1, 2)])
        self.gear_adr = m.jnt_qposadr[m.joint("gear_free").id]
        self.gear_body = m.body("gear").id
        self.fixture = m.body("fixture").id
        self.hand = m.body("gripper0_eef").id
        self.site = m.site("gripper0_grip_site").id
        jid = [m.joint(f"robot0_joint{i + 1}").id for i in range(7)]
        self.q_low, self.q_high = m.jnt_range[jid, 0].copy(), m.jnt_range[jid, 1].copy()
        gear_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == self.gear_body]
        robot = [g for g in range(m.ngeom)
                 if m.body(m.geom_bodyid[g]).name.startswith(("robot0_", "gripper0_"))
                 and m.geom_contype[g] + m.geom_conaffinity[g] > 0]
        static = [m.geom(n).id for n in ("table_collision", "plate", "peg", "peg_tip")]
        self.checker = CollisionChecker(m, self.arm_qpos, robot, static, gear_geoms, self.gear_body,
                                        tolerance=2e-3)
        self.planner = JointSpacePlanner(self.checker, self.q_low, self.q_high, planner)
        self._ik_data = mujoco.MjData(m)

    def sync(self, obs: dict[str, np.ndarray], attach: bool = False) -> None:
        """Set the private scene to the observed joints, gear and fixture (and attach the gear if held)."""
        s = np.asarray(obs[STATE], dtype=np.float64)
        qpos = self.checker.data.qpos
        qpos[self.arm_qpos] = s[:7]
        qpos[self.fingers] = s[14:16]
        g = np.asarray(obs["gear_pose"], dtype=np.float64)
        qpos[self.gear_adr : self.gear_adr + 7] = g
        peg = np.asarray(obs["peg_pose"][:3], dtype=np.float64)
        self.model.body_pos[self.fixture] = [peg[0], peg[1], peg[2] - PEG_TOP_ABOVE_PLATE - 2 * PLATE_HALF[2]]
        mujoco.mj_kinematics(self.model, self.checker.data)
        self.checker.attach(self.hand if attach else None)

    def ik(self, pos: np.ndarray, seed: np.ndarray) -> np.ndarray:
        """Joint configuration placing the grip site at ``pos`` pointing down (R_DOWN)."""
        self._ik_data.qpos[:] = self.checker.data.qpos
        return solve_ik(self.model, self._ik_data, self.arm_qpos, self.arm_dof, self.site, np.asarray(pos, float),
                        R_DOWN, seed, self.q_low, self.q_high)

    def grip_pos(self, q: np.ndarray) -> np.ndarray:
        """Grip-site position for joints ``q``."""
        self._ik_data.qpos[:] = self.checker.data.qpos
        self._ik_data.qpos[self.arm_qpos] = q
        mujoco.mj_kinematics(self.model, self._ik_data)
        return self._ik_data.site_xpos[self.site].copy()


# -- targets shared by MP, DMP and the scripted expert --------------------------------------------------
def pick_xy(obs: dict[str, np.ndarray], cfg: GearSkillConfig) -> np.ndarray:
    """Where the pick-up closes: the tray centre, or the seen gear if it lies outside the tray."""
    g = np.asarray(obs["gear_pose"][:2], dtype=np.float64)
    return g.copy() if np.linalg.norm(g - GEAR_NOMINAL_XY) > cfg.tray_capture else GEAR_NOMINAL_XY.copy()


def grasp_pos(obs: dict[str, np.ndarray], cfg: GearSkillConfig) -> np.ndarray:
    xy = pick_xy(obs, cfg)
    return np.array([xy[0], xy[1], TABLE_Z + GRASP_DZ - 0.003])


def pre_insert_pos(obs: dict[str, np.ndarray], cfg: GearSkillConfig) -> np.ndarray:
    """Grip site above the peg assuming a centred grasp (the nominal pose)."""
    p = np.asarray(obs["peg_pose"][:3], dtype=np.float64)
    return np.array([p[0], p[1], p[2] + cfg.pre_insert_clearance + GRASP_DZ])


def insert_pos(obs: dict[str, np.ndarray], cfg: GearSkillConfig) -> np.ndarray:
    """Grip site with the gear seated on the plate, assuming a centred grasp."""
    p = np.asarray(obs["peg_pose"][:3], dtype=np.float64)
    return np.array([p[0], p[1], p[2] - PEG_TOP_ABOVE_PLATE + GRASP_DZ + 0.002])


Segment = tuple[np.ndarray, float]  # (waypoints (K, 7), gripper command)


def cartesian_line(kin: GearKinematics, q_start: np.ndarray, p_end: np.ndarray, step: float) -> np.ndarray:
    """Joint waypoints moving the grip site on a straight line to ``p_end``, IK every ``step`` metres.

    Straight joint-space interpolation bends the Cartesian path by millimetres, which for an insertion
    is as large as the clearance; the contact segments therefore go straight in Cartesian space.

    Returns:
        array, shape (K, 7), without the start.
    """
    p0 = kin.grip_pos(q_start)
    n = max(1, int(np.ceil(np.linalg.norm(np.asarray(p_end) - p0) / step)))
    out, q = [], np.asarray(q_start, dtype=np.float64)
    for k in range(1, n + 1):
        q = kin.ik(p0 + (np.asarray(p_end) - p0) * k / n, q)
        out.append(q)
    return np.array(out)


def plan_subtask(kin: GearKinematics, task: str, obs: dict[str, np.ndarray], cfg: GearSkillConfig,
                 use_planner: bool = True) -> list[Segment]:
    """Joint-space segments of an MP sub-task from ``obs``.

    ``use_planner=False`` replaces RRT-Connect by a straight joint-space segment (the scripted expert's
    teleoperation-like motion). Raises :class:`PlanningFailure` when IK or the planner fails.
    """
    q = np.asarray(obs[STATE][:7], dtype=np.float64)
    if task == "pick":
        kin.sync(obs, attach=False)
        g = grasp_pos(obs, cfg)
        q_pre = kin.ik(g + np.array([0.0, 0.0, cfg.approach_height]), q)
        free = kin.planner.plan(q, q_pre) if use_planner else densify(np.stack([q, q_pre]), cfg.planner.max_joint_step)
        down = cartesian_line(kin, q_pre, g, cfg.cartesian_step)
        close = np.repeat(down[-1][None], cfg.close_steps, 0)
        up = cartesian_line(kin, down[-1], [g[0], g[1], TABLE_Z + cfg.lift_height], cfg.cartesian_step)
        return [(free, -1.0), (down, -1.0), (close, 1.0), (up, 1.0)]
    if task == "move":
        kin.sync(obs, attach=True)
        q_pre = kin.ik(pre_insert_pos(obs, cfg), q)
        free = kin.planner.plan(q, q_pre) if use_planner else densify(np.stack([q, q_pre]), cfg.planner.max_joint_step)
        return [(free, 1.0), (np.repeat(q_pre[None], cfg.settle_steps, 0), 1.0)]
    if task == "insert":
        kin.sync(obs, attach=True)
        down = cartesian_line(kin, q, insert_pos(obs, cfg), cfg.cartesian_step / 4)
        return [(down, 1.0), (np.repeat(down[-1][None], cfg.settle_steps, 0), 1.0)]
    raise InvalidInputError(f"unknown sub-task {task!r}; use one of {SUBTASKS}")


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


def subtask_success(task: str, obs: dict[str, np.ndarray], cfg: GearSkillConfig | None = None) -> bool:
    """Whether a sub-task achieved its goal (Table 2's per-sub-task success)."""
    cfg = cfg or GearSkillConfig()
    if task == "pick":
        return holding(obs, cfg) and obs["gear_pose"][2] > TABLE_Z + 0.05
    if task == "move":
        return holding(obs, cfg) and gear_near_peg(obs, radius=0.03)
    if task == "insert":
        return seated(obs)
    raise InvalidInputError(f"unknown sub-task {task!r}")


def _state_space() -> gym.spaces.Box:
    return gym.spaces.Box(-np.inf, np.inf, (16,), np.float32)


def _env_action_space() -> gym.spaces.Box:
    return gym.spaces.Box(-np.inf, np.inf, (8,), np.float64)


class SegmentSkill(Skill):
    """A skill that plays joint-space segments computed when it is selected (MP and DMP variants).

    S_ω is the joint state (16,); A_ω the joint targets + gripper (8,). A planning failure at selection
    ends the activation with FAILURE (the skill then holds still for the one tick the composer runs).
    Losing the gear while carrying it (move/insert) ends it with FAILURE too.
    """

    def __init__(self, name: str, task: str, kin: GearKinematics, cfg: GearSkillConfig,
                 dynamics: Dynamics | None = None) -> None:
        if task not in SUBTASKS:
            raise InvalidInputError(f"unknown sub-task {task!r}; use one of {SUBTASKS}")
        super().__init__(name, _state_space(), _env_action_space(), dynamics)
        self.task, self.kin, self.cfg = task, kin, cfg
        self._can_start = initiation(task, cfg)
        self.plan: np.ndarray = np.zeros((0, 8))
        self._i = 0

    def make_segments(self, obs: dict[str, np.ndarray]) -> list[Segment]:
        return plan_subtask(self.kin, self.task, obs, self.cfg, use_planner=True)

    def on_selected(self, shared_state: Any, rng: np.random.Generator) -> None:
        super().on_selected(shared_state, rng)
        self._i = 0
        self._z: list[float] = []
        q = np.asarray(shared_state[STATE][:7], dtype=np.float64)
        try:
            segs = self.make_segments(shared_state)
        except PlanningFailure as e:
            self.plan = np.concatenate([q, [self._grip_now(shared_state)]])[None]
            self.finish(SkillStatus.FAILURE, f"planning failed: {e}")
            return
        self.plan = np.concatenate([np.column_stack([w, np.full(len(w), g)]) for w, g in segs])

    @staticmethod
    def _grip_now(obs: dict[str, np.ndarray]) -> float:
        return 1.0 if finger_opening(obs) < 0.035 else -1.0

    def observe(self, shared_state: Any) -> np.ndarray:
        return np.asarray(shared_state[STATE], dtype=np.float32)

    def act(self, observation: np.ndarray) -> np.ndarray:
        a = self.plan[min(self._i, len(self.plan) - 1)].copy()
        self._i += 1
        return a

    def can_start(self, shared_state: Any) -> bool:
        return bool(self._can_start(shared_state))

    def step(self, shared_state: Any) -> Any:
        q = np.asarray(shared_state[STATE][:7], np.float64)
        # A lost gear ends move/insert as a failure before the next command (the composer re-selects).
        if self.task in ("move", "insert") and not holding(shared_state, self.cfg) and not seated(shared_state):
            self.finish(SkillStatus.FAILURE, "the gear was dropped")
            return np.concatenate([q, [-1.0]])
        # The insert is a guarded move: when the hand lags its command by more than guard_distance
        # (the gear is blocked), it stops and holds instead of forcing the wrist.
        if self.task == "insert" and 0 < self._i <= len(self.plan):
            here = self.kin.grip_pos(q)
            self._z.append(here[2])
            lag = np.linalg.norm(self.kin.grip_pos(self.plan[self._i - 1, :7]) - here)
            stalled = len(self._z) > 3 and self._z[-4] - self._z[-1] < 0.001
            if lag > self.cfg.guard_distance and stalled:
                self.finish(SkillStatus.FAILURE, f"guarded move stopped: blocked {lag * 1000:.1f} mm short")
                return np.concatenate([q, [1.0]])
        return super().step(shared_state)

    def termination(self, shared_state: Any) -> float:
        return 1.0 if self._i >= len(self.plan) else 0.0


class MPSkill(SegmentSkill):
    """Motion-planning variant (OMPL RRT-Connect for free space)."""


class DMPGearSkill(SegmentSkill):
    """DMP variant: the sub-task's main joint-space motion from a DMP imitating MP trajectories.

    The DMP generalises the MP motion of the sub-task's first segment (approach / transfer / descend) to
    the new start (current joints) and goal (the same IK configuration the MP skill would plan to); the
    short contact segments that follow (descend, close, lift) are the same straight segments as MP's.
    """

    def __init__(self, name: str, task: str, kin: GearKinematics, cfg: GearSkillConfig, model: DMPModel,
                 dynamics: Dynamics | None = None) -> None:
        super().__init__(name, task, kin, cfg, dynamics)
        self.model = model

    def make_segments(self, obs: dict[str, np.ndarray]) -> list[Segment]:
        segs = plan_subtask(self.kin, self.task, obs, self.cfg, use_planner=False)
        q = np.asarray(obs[STATE][:7], dtype=np.float64)
        first, grip = segs[0]
        traj = self.model.rollout(q, first[-1])[1:]
        return [(traj, grip), *segs[1:]]


def mp_reference(kin: GearKinematics, task: str, obs: dict[str, np.ndarray], cfg: GearSkillConfig) -> np.ndarray:
    """The MP trajectory of a sub-task's first segment, start included: array, shape (K, 7), for DMPs."""
    segs = plan_subtask(kin, task, obs, cfg, use_planner=True)
    q = np.asarray(obs[STATE][:7], dtype=np.float64)
    return np.concatenate([q[None], segs[0][0]])


def cnn_initiation(task: str, cfg: GearSkillConfig) -> Callable[[Any], bool]:
    return initiation(task, cfg)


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


def expert_insert_action(kin: GearKinematics, obs: dict[str, np.ndarray], cfg: GearSkillConfig,
                         rng: np.random.Generator, noise: float = 0.0007, max_xy: float = 0.004,
                         dz: float = 0.004) -> np.ndarray:
    """The scripted (teleoperation-like) insert: align the hole with the peg, then descend; (8,) action.

    Uses the true gear and peg poses (a demonstrator sees the parts); jitter of ``noise`` m per tick.
    """
    q = np.asarray(obs[STATE][:7], dtype=np.float64)
    kin.sync(obs, attach=True)
    grip = kin.grip_pos(q)
    g, p = np.asarray(obs["gear_pose"][:3], float), np.asarray(obs["peg_pose"][:3], float)
    e = p[:2] - g[:2]
    n = np.linalg.norm(e)
    move = e if n < max_xy else e / n * max_xy
    target = grip.copy()
    target[:2] += move + rng.normal(0, noise, 2)
    floor = insert_pos(obs, cfg)[2]
    if n < 0.0015 or g[2] < p[2] - 0.003:
        target[2] = max(floor, grip[2] - dz)
    q_next = kin.ik(target, q)
    return np.concatenate([q_next, [1.0]])


def segments_to_actions(segs: Sequence[Segment]) -> np.ndarray:
    """array, shape (K, 8): joint targets + gripper of concatenated segments."""
    return np.concatenate([np.column_stack([w, np.full(len(w), g)]) for w, g in segs])
