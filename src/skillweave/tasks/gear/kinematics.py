"""Gear-assembly geometry shared by the MP/DMP skills and the scripted demonstrator: kinematics, IK and
collision checking on a private copy of the scene, grasp and insert targets, and sub-task segments.

The pick-up targets the tray's nominal gear position (a funnel grasp, see :mod:`skillweave.tasks.gear.env`);
the insert goes open-loop to the nominal pose computed from the peg pose and a centred grasp.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: it fixes the GL backend then
import mujoco

from skillweave.core.episode import STATE
from skillweave.core.validation import InvalidInputError
from skillweave.skills.motion_planning import (
    CollisionChecker,
    JointSpacePlanner,
    PlannerConfig,
    densify,
    solve_ik,
)
from skillweave.tasks.gear.env import (
    GEAR_NOMINAL_XY,
    PEG_TOP_ABOVE_PLATE,
    PLATE_HALF,
    TABLE_Z,
    scene_xml,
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


Segment = tuple[np.ndarray, float]  # (waypoints (K, 7), gripper command): skills.plan.join_segments plays them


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
