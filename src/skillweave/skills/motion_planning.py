"""Sampling-based motion planning in joint space: OMPL RRT-Connect with MuJoCo collision checking.

The planner works on a private copy of the simulator state, so planning never disturbs the episode. A
grasped object can be attached to the hand: it is then moved with the hand while checking, and its
contacts with the static scene count as collisions. A plan that is not found within the budget raises
:class:`PlanningFailure`, which the skills turn into a recorded skill failure.

Determinism: the budget counts collision checks, not seconds, so a loaded machine plans the same path as an
idle one. A start and goal joined by a collision-free straight motion are returned without sampling (the
common case in the gear scene), and every found path is shortened by deterministic string pulling (OMPL's
own simplifiers are randomised or time-bounded). A query that needs RRT-Connect draws from RNGs that OMPL
seeds from one process-global seed generator, so its path used to depend on how many RNGs the process had
created before (which queries a sweep worker had planned): each such query now restarts that generator
from ``PlannerConfig.seed`` first (:func:`_seed_query`), so the same query plans the same path in any
process, in any order.
"""

from __future__ import annotations

import itertools
from collections.abc import Collection
from dataclasses import dataclass

import mujoco
import numpy as np

from skillweave.core.validation import InvalidInputError
from skillweave.skills.plan import PlanningFailure


@dataclass(frozen=True)
class PlannerConfig:
    """RRT-Connect settings.

    Args:
        max_checks: collision checks RRT-Connect may spend per query (a deterministic budget).
        range: RRT-Connect's maximum extension (rad) per tree step; 0 lets OMPL choose.
        resolution: collision checking resolution along edges, as a fraction of the space extent.
        max_joint_step: joint-space step (rad) between consecutive output waypoints (one per control tick).
        seed: OMPL's RNG seed, restarted for every RRT-Connect query (``None`` leaves OMPL's own seeding: a
            query's path then depends on the queries planned before it in the process).
    """

    max_checks: int = 20_000
    range: float = 0.0
    resolution: float = 0.005
    max_joint_step: float = 0.04
    seed: int | None = 0


class CollisionChecker:
    """Is a joint configuration collision-free? Uses ``mj_kinematics`` + ``mj_collision`` on a private MjData.

    Args:
        model: the scene.
        arm_qpos_idx: array, shape (7,): qpos addresses of the arm joints.
        robot_geoms: geom ids of the robot (arm + hand + fingers).
        obstacle_geoms: geom ids the robot (and an attached object) must not penetrate.
        object_geoms: geom ids of the movable object (an obstacle unless attached).
        object_body: body id of the movable object (must have a free joint).
        tolerance: penetration depth (m) tolerated, absorbing resting contacts.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        arm_qpos_idx: np.ndarray,
        robot_geoms: Collection[int],
        obstacle_geoms: Collection[int],
        object_geoms: Collection[int],
        object_body: int,
        tolerance: float = 1e-3,
    ) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.arm_qpos_idx = np.asarray(arm_qpos_idx)
        self.robot = frozenset(robot_geoms)
        self.obstacles = frozenset(obstacle_geoms)
        self.object = frozenset(object_geoms)
        jnt = int(model.body_jntadr[object_body])
        if jnt < 0 or model.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE:
            raise InvalidInputError("the movable object must be a body with a free joint")
        self.object_qpos = int(model.jnt_qposadr[jnt])
        self.tolerance = tolerance
        self.attached_to: int | None = None
        self._rel_pos = np.zeros(3)
        self._rel_quat = np.array([1.0, 0, 0, 0])
        self.n_checks = 0

    def sync(self, qpos: np.ndarray, body_pos: np.ndarray | None = None) -> None:
        """Copy the current episode state (qpos; and fixture poses via ``model.body_pos``, shared)."""
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)

    def attach(self, body: int | None) -> None:
        """Attach the movable object rigidly to ``body`` at their current relative pose (None detaches)."""
        self.attached_to = body
        if body is None:
            return
        d = self.data
        mujoco.mj_kinematics(self.model, d)
        obj_pos = d.qpos[self.object_qpos : self.object_qpos + 3]
        obj_quat = d.qpos[self.object_qpos + 3 : self.object_qpos + 7]
        inv = np.empty(4)
        mujoco.mju_negQuat(inv, d.xquat[body])
        self._rel_pos = np.empty(3)
        mujoco.mju_rotVecQuat(self._rel_pos, obj_pos - d.xpos[body], inv)
        self._rel_quat = np.empty(4)
        mujoco.mju_mulQuat(self._rel_quat, inv, obj_quat)

    def is_valid(self, q: np.ndarray) -> bool:
        """Whether arm configuration ``q`` (7,) is collision-free."""
        self.n_checks += 1
        m, d = self.model, self.data
        d.qpos[self.arm_qpos_idx] = q
        mujoco.mj_kinematics(m, d)
        if self.attached_to is not None:
            b = self.attached_to
            pos = np.empty(3)
            mujoco.mju_rotVecQuat(pos, self._rel_pos, d.xquat[b])
            quat = np.empty(4)
            mujoco.mju_mulQuat(quat, d.xquat[b], self._rel_quat)
            d.qpos[self.object_qpos : self.object_qpos + 3] = d.xpos[b] + pos
            d.qpos[self.object_qpos + 3 : self.object_qpos + 7] = quat
            mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        moving = self.robot | self.object if self.attached_to is not None else self.robot
        blocking = self.obstacles if self.attached_to is not None else self.obstacles | self.object
        for c in d.contact[: d.ncon]:
            g1, g2 = c.geom1, c.geom2
            if ((g1 in moving and g2 in blocking) or (g2 in moving and g1 in blocking)) and c.dist < -self.tolerance:
                if self.attached_to is not None and (g1 in self.object or g2 in self.object) and (
                    g1 in self.robot or g2 in self.robot
                ):
                    continue
                return False
        return True


def solve_ik(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    arm_qpos_idx: np.ndarray,
    arm_dof_idx: np.ndarray,
    site: int,
    target_pos: np.ndarray,
    target_rot: np.ndarray,
    q_seed: np.ndarray,
    q_low: np.ndarray,
    q_high: np.ndarray,
    iters: int = 200,
    tol: float = 1e-4,
    damping: float = 1e-3,
) -> np.ndarray:
    """Damped least-squares IK for a site pose, pulled towards ``q_seed`` in the null space.

    Args:
        data: scratch MjData (its qpos is overwritten).
        target_pos: array, shape (3,); target_rot: array, shape (3, 3).

    Returns:
        array, shape (7,): joint configuration within limits.

    Raises:
        PlanningFailure: if the residual stays above 2 mm / 0.02 rad.
    """
    q = np.array(q_seed, dtype=np.float64)
    jac = np.zeros((6, model.nv))
    err = np.zeros(6)
    reg, eye = damping * np.eye(6), np.eye(7)  # (loop invariants, hoisted: the same values every iteration)
    for _ in range(iters):
        data.qpos[arm_qpos_idx] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        err[:3] = target_pos - data.site_xpos[site]
        cur = data.site_xmat[site].reshape(3, 3)
        r = (target_rot @ cur.T).ravel()
        err[3] = 0.5 * (r[7] - r[5])
        err[4] = 0.5 * (r[2] - r[6])
        err[5] = 0.5 * (r[3] - r[1])
        if np.linalg.norm(err[:3]) < tol and np.linalg.norm(err[3:]) < 10 * tol:
            break
        mujoco.mj_jacSite(model, data, jac[:3], jac[3:], site)
        J = jac[:, arm_dof_idx]
        JJt = J @ J.T + reg
        dq = J.T @ np.linalg.solve(JJt, err)
        null = eye - J.T @ np.linalg.solve(JJt, J)
        dq += 0.1 * null @ (q_seed - q)
        # np.clip's wrapper costs more than the IK step's arithmetic; minimum/maximum give the same values
        q = np.minimum(np.maximum(q + np.minimum(np.maximum(dq, -0.2), 0.2), q_low), q_high)
    if np.linalg.norm(err[:3]) > 2e-3 or np.linalg.norm(err[3:]) > 2e-2:
        raise PlanningFailure(f"IK did not converge (position error {np.linalg.norm(err[:3]) * 1000:.1f} mm)")
    return q


class JointSpacePlanner:
    """OMPL RRT-Connect over the 7 arm joints.

    Args:
        checker: collision checker (its state must be synced to the episode before each query).
        q_low, q_high: arrays, shape (7,): joint limits (the planning bounds).
        config: planner settings.
    """

    def __init__(self, checker: CollisionChecker, q_low: np.ndarray, q_high: np.ndarray,
                 config: PlannerConfig | None = None) -> None:
        from ompl import base as ob
        from ompl import geometric as og

        self._ob, self._og = ob, og
        self.checker = checker
        self.config = config or PlannerConfig()
        self.q_low = np.asarray(q_low, float)
        self.q_high = np.asarray(q_high, float)
        _init_ompl(self.config.seed)
        self.last_planning_checks = 0

    def plan(self, q_start: np.ndarray, q_goal: np.ndarray) -> np.ndarray:
        """A collision-free joint path, densified to ``max_joint_step``.

        Returns:
            array, shape (K, 7): waypoints from ``q_start`` (excluded) to ``q_goal`` (included).

        Raises:
            PlanningFailure: invalid start/goal, or no path within ``max_checks`` collision checks.
        """
        ob, og = self._ob, self._og
        q_start = np.clip(np.asarray(q_start, float), self.q_low, self.q_high)
        q_goal = np.asarray(q_goal, float)
        if not self.checker.is_valid(q_goal):
            raise PlanningFailure("the goal configuration is in collision")
        if not self.checker.is_valid(q_start):
            raise PlanningFailure("the start configuration is in collision")
        space = ob.RealVectorStateSpace(7)
        bounds = ob.RealVectorBounds(7)
        for i in range(7):
            bounds.setLow(i, float(self.q_low[i]))
            bounds.setHigh(i, float(self.q_high[i]))
        space.setBounds(bounds)
        ss = og.SimpleSetup(space)
        checker = self.checker
        checks = [0]

        def valid(state) -> bool:
            checks[0] += 1
            return checker.is_valid(np.array([state[i] for i in range(7)]))

        ss.setStateValidityChecker(valid)
        ss.getSpaceInformation().setStateValidityCheckingResolution(self.config.resolution)
        start, goal = space.allocState(), space.allocState()
        for i in range(7):
            start[i] = float(q_start[i])
            goal[i] = float(q_goal[i])
        ss.setStartAndGoalStates(start, goal)
        ss.setup()
        si = ss.getSpaceInformation()
        self.last_planning_checks = 0
        if si.checkMotion(start, goal):
            return densify(np.stack([q_start, q_goal]), self.config.max_joint_step)
        _seed_query(self.config.seed)  # before RRT-Connect and its sampler create their RNGs
        planner = og.RRTConnect(si)
        if self.config.range > 0:
            planner.setRange(self.config.range)
        ss.setPlanner(planner)
        budget = self.config.max_checks
        status = ss.solve(ob.PlannerTerminationCondition(lambda: checks[0] >= budget))
        self.last_planning_checks = checks[0]
        if not ss.haveExactSolutionPath() or "Exact" not in str(status):
            raise PlanningFailure(f"RRT-Connect found no path within {budget} collision checks ({status})")
        path = ss.getSolutionPath()
        pts = np.array([[path.getState(k)[i] for i in range(7)] for k in range(path.getStateCount())])
        return densify(string_pull(pts, lambda a, b: _motion_valid(si, space, a, b)), self.config.max_joint_step)


_OMPL_READY = False


def _init_ompl(seed: int | None) -> None:
    """Quiet OMPL's info logging and seed its seed generator (once per process)."""
    global _OMPL_READY
    if _OMPL_READY:
        return
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_WARN)
    if seed is not None:
        ou.RNG.setSeed(int(seed) + 1)
    _OMPL_READY = True


def _seed_query(seed: int | None) -> None:
    """Restart OMPL's process-global seed generator at ``seed``, so the RNGs a query creates after this call
    (RRT-Connect's state sampler) draw the same streams whatever the process planned before.

    Every ``ompl::RNG`` takes its seed from that generator when it is constructed. ``RNG.setSeed`` after
    the first RNG exists still reseeds the generator but logs an error that earlier RNGs keep their
    streams; that is harmless here, since a query uses only RNGs it creates itself, so the log is silenced
    around the call. (tests/skills/test_planner_determinism.py plans the same queries in two processes in
    different orders and compares the paths.)
    """
    if seed is None:
        return
    from ompl import util as ou

    level = ou.getLogLevel()
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    try:
        ou.RNG.setSeed(int(seed) + 1)  # OMPL rejects a seed of 0
    finally:
        ou.setLogLevel(level)


def _motion_valid(si, space, a: np.ndarray, b: np.ndarray) -> bool:
    sa, sb = space.allocState(), space.allocState()
    for i in range(len(a)):
        sa[i], sb[i] = float(a[i]), float(b[i])
    return bool(si.checkMotion(sa, sb))


def string_pull(waypoints: np.ndarray, motion_valid) -> np.ndarray:
    """Shorten a valid path deterministically: from each kept vertex jump to the furthest later vertex that a
    valid straight motion reaches. ``waypoints`` (K, d) → (K', d) with K' ≤ K, same start and goal."""
    out, i = [waypoints[0]], 0
    while i < len(waypoints) - 1:
        j = len(waypoints) - 1
        while j > i + 1 and not motion_valid(waypoints[i], waypoints[j]):
            j -= 1
        out.append(waypoints[j])
        i = j
    return np.array(out)


def densify(waypoints: np.ndarray, max_step: float) -> np.ndarray:
    """Linear interpolation so no joint moves more than ``max_step`` between rows.

    Args:
        waypoints: array, shape (K, 7), including the start as row 0.

    Returns:
        array, shape (M, 7) without the start row.
    """
    out = []
    for a, b in itertools.pairwise(waypoints):
        n = max(1, int(np.ceil(np.abs(b - a).max() / max_step)))
        for k in range(1, n + 1):
            out.append(a + (b - a) * k / n)
    if not out:
        return waypoints[-1:].copy()
    return np.array(out)
