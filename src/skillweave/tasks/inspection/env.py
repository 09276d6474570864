"""Camera-observed tabletop inspection (thesis §5.4, Fig 34): a Franka Panda visits four parts of an assembly in order.

The scene is the gear-assembly scene of :mod:`skillweave.tasks.gear.env` (robosuite's Panda, gripper and
table, position servos with gravity compensation, simulated and rendered with plain ``mujoco``) with the gear and
its fixture taken out and four parts put on the table: a red base plate, a green gear, a blue peg and a purple
small gear (distinct colours and outlines, so the wrist camera's image tells them apart). The wrist camera sits
at the fingertips and looks straight down.

A part is *inspected* when the camera comes within ``visit_radius`` (3-D) of its inspection point, the point
``inspect_height`` above the part on the table, and only in order: part k counts after parts 0..k-1. The episode
terminates when all four are inspected (reward 1 then, else 0) and truncates at ``max_steps``.

With ``moving=True`` every part circles its own centre on the table top (radius 25-40 mm, speed up to
``motion_speed``, seeded phase and direction), so the same camera pose sees different images over time (§5.4:
"forces the latent space to represent a finer level of discrimination"). The parts are kinematic (mocap) and
have no collision geometry: the arm never pushes them and they never block it.

Action: ``Box(3)``, an end-effector displacement in metres, clipped to length ``max_step`` and the resulting
target to the workspace box. Damped-least-squares IK (MuJoCo's site Jacobian, position and orientation, with a
null-space pull towards the home posture) turns the target into joint targets that the arm's servos track; the
gripper keeps its downward orientation so the camera keeps looking at the table.

Observation (a ``Dict``):
    ``image``: uint8 (H, W, 3), the wrist camera, H = W = ``image_size``.
    ``eef_pos``: float64 (3,), the camera position (= the grip site) in the world frame (m).
    ``n_visited``: float64 (1,), number of parts inspected so far.
    ``parts``: float64 (4, 3), the parts' positions on the table top (privileged: the scripted expert and the
    metrics read it; a person sees the image).
"""

from __future__ import annotations

import copy
import functools
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, fields
from typing import Any

import gymnasium as gym
import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")
import mujoco

from skillweave.core.validation import InvalidInputError
from skillweave.envs.mujoco_env import MujocoEnv
from skillweave.tasks.gear.env import HOME_Q, N_JOINTS, TABLE_Z, _look_at, _ring, scene_xml

PART_NAMES = ("red base", "green gear", "blue peg", "purple small gear")
N_PARTS = len(PART_NAMES)
PART_RGBA = np.array(
    [[0.85, 0.12, 0.10, 1.0], [0.15, 0.70, 0.20, 1.0], [0.12, 0.25, 0.90, 1.0], [0.60, 0.15, 0.75, 1.0]]
)
# Where the parts' centres are drawn (world x, y, m): in front of the robot, within the reach of a downward
# gripper at inspection height.
PART_REGION = ((-0.24, 0.14), (-0.24, 0.24))
# The box the commanded end-effector position is clipped to (world, m).
WORKSPACE = ((-0.34, 0.16), (-0.30, 0.30), (TABLE_Z + 0.05, TABLE_Z + 0.40))
START_HEIGHT = 0.26  # the camera starts this far above the table top, over a random point of the near half
CAMERA = "wrist"
OVERVIEW = "overview"


@dataclass(frozen=True)
class InspectionConfig:
    """Scene and task settings.

    Args:
        moving: whether the parts circle on the table top during the episode.
        image_size: square wrist-camera resolution in pixels.
        max_steps: episode step cap (truncation).
        max_step: the longest end-effector displacement per action (m).
        control_hz: control frequency; each step runs ``1 / (control_hz * 0.002)`` physics steps.
        visit_radius: a part is inspected when the camera is this close to its inspection point (m, 3-D).
        inspect_height: height of the inspection point above the table top (m).
        min_separation: the smallest distance between two parts' centres (m); with ``moving``, between the
            centres of their circles, plus the largest radius (0.04 m), so moving parts keep >= 0.11 m apart.
        motion_speed: the fastest a moving part travels (m/s); each part gets 60-100 % of it.
        start_spread: half-width (m) of the region the camera starts over, around (-0.2, 0).
        render: whether observations carry the image (scripted checks can switch it off).
    """

    moving: bool = False
    image_size: int = 64
    max_steps: int = 250
    max_step: float = 0.02
    control_hz: float = 10.0
    visit_radius: float = 0.04
    inspect_height: float = 0.14
    min_separation: float = 0.15
    motion_speed: float = 0.02
    start_spread: float = 0.08
    render: bool = True

    def __post_init__(self) -> None:
        if not 16 <= self.image_size <= 256:
            raise InvalidInputError(f"InspectionConfig.image_size must be in [16, 256], got {self.image_size}")
        for f in ("max_step", "control_hz", "visit_radius", "inspect_height", "min_separation"):
            if not getattr(self, f) > 0:
                raise InvalidInputError(f"InspectionConfig.{f} must be > 0, got {getattr(self, f)}")
        if self.max_steps < 1:
            raise InvalidInputError(f"InspectionConfig.max_steps must be >= 1, got {self.max_steps}")
        if self.motion_speed < 0 or self.start_spread < 0:
            raise InvalidInputError("InspectionConfig.motion_speed and start_spread must be >= 0")


def _teeth(parent: ET.Element, name: str, r: float, n: int, size: tuple[float, float, float], z: float, rgba: str):
    """n box teeth around a gear rim of radius r (tooth half-sizes radial, tangential, vertical)."""
    for k in range(n):
        a = 2 * np.pi * (k + 0.5) / n
        ET.SubElement(parent, "geom", name=f"{name}{k}", type="box", size=" ".join(f"{s:.4f}" for s in size),
                      pos=f"{(r + size[0]) * np.cos(a):.5f} {(r + size[0]) * np.sin(a):.5f} {z:.5f}",
                      euler=f"0 0 {a:.5f}", rgba=rgba)


@functools.lru_cache(maxsize=1)
def inspection_xml() -> str:
    """The MJCF of the inspection scene: the gear-assembly scene without gear, fixture and its cameras, plus four
    mocap parts and a downward wrist camera."""
    root = ET.fromstring(scene_xml())
    world = root.find("worldbody")
    for name in ("fixture", "gear", "head"):
        el = world.find(f"*[@name='{name}']")
        world.remove(el)
    # offscreen buffer for image_size up to 256
    root.find("visual/global").attrib.update(offwidth="256", offheight="256")
    eef = root.find(".//body[@name='gripper0_eef']")
    eef.remove(eef.find("camera[@name='wrist']"))
    # The camera looks along the eef body's +z (the approach axis, straight down); with the home orientation its
    # image "up" is world +x (away from the robot) and "right" world -y, the view of a person behind the robot.
    ET.SubElement(eef, "camera", name=CAMERA, pos="0 0 0", xyaxes="-1 0 0 0 1 0", fovy="60")

    # Matte materials: the default specular highlight washes the colours out towards white in a top view.
    asset = root.find("asset")
    for k, c in enumerate(PART_RGBA):
        ET.SubElement(asset, "material", name=f"part{k}_mat", rgba=" ".join(f"{v:.2f}" for v in c),
                      specular="0", shininess="0", reflectance="0")
    ET.SubElement(asset, "material", name="peg_foot_mat", rgba="0.05 0.10 0.45 1", specular="0", shininess="0")
    # A top-down overview of the part region, oriented like the wrist image (up = +x, right = -y), for a person
    # teleoperating: the wrist camera alone rarely shows every part.
    over = [-0.05, 0.0, TABLE_Z + 2.5]  # high and narrow: the arm in between is not magnified much
    ET.SubElement(world, "camera", name=OVERVIEW, pos=" ".join(map(str, over)),
                  xyaxes=_look_at(over, [-0.05, 0.0, TABLE_Z], up=(1.0, 0.0, 0.0)), fovy="14.6")
    rgba = [" ".join(f"{v:.2f}" for v in c) for c in PART_RGBA]
    bodies = [ET.SubElement(world, "body", name=f"part{k}", mocap="true", pos=f"0 0 {TABLE_Z}") for k in range(4)]
    base, gear, peg, small = bodies
    # red base: a plate with a raised rim on one side (an L from above)
    ET.SubElement(base, "geom", name="base_plate", type="box", size="0.045 0.035 0.008", pos="0 0 0.008",
                  rgba=rgba[0])
    ET.SubElement(base, "geom", name="base_rim", type="box", size="0.010 0.035 0.012", pos="0.035 0 0.020",
                  rgba=rgba[0])
    # green gear: a hollow disc with 12 teeth
    _ring(gear, "gear_disc", 0.008, 0.030, 0.006, 0.006, rgba[1], n=16)
    _teeth(gear, "gear_tooth", 0.030, 12, (0.005, 0.004, 0.006), 0.006, rgba[1])
    # blue peg: an upright cylinder on a dark-blue square foot (a disc on a square from above)
    ET.SubElement(peg, "geom", name="peg_foot", type="box", size="0.022 0.022 0.004", pos="0 0 0.004",
                  material="peg_foot_mat")
    ET.SubElement(peg, "geom", name="peg_body", type="cylinder", size="0.012 0.030", pos="0 0 0.038", rgba=rgba[2])
    # purple small gear: a small hollow disc with 8 teeth
    _ring(small, "small_disc", 0.005, 0.017, 0.005, 0.005, rgba[3], n=12)
    _teeth(small, "small_tooth", 0.017, 8, (0.004, 0.003, 0.005), 0.005, rgba[3])
    for k, b in enumerate(bodies):
        for g in b.iter("geom"):
            if "material" not in g.attrib:
                g.attrib.pop("rgba", None)
                g.set("material", f"part{k}_mat")
            # visual only: kinematic parts must not push the arm (and contacts would cost physics time)
            g.set("contype", "0")
            g.set("conaffinity", "0")
            g.set("group", "2")
            for attr in ("friction", "density", "condim", "solref"):
                g.attrib.pop(attr, None)
    return ET.tostring(root, encoding="unicode")


@functools.lru_cache(maxsize=1)
def _compiled_model() -> mujoco.MjModel:
    """The compiled scene (compiling robosuite's meshes takes seconds; every env gets its own copy)."""
    return mujoco.MjModel.from_xml_string(inspection_xml())


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.array([u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]])


def _rotation_error(r: np.ndarray, r_target: np.ndarray) -> np.ndarray:
    """array (3,): the axis-angle-like error that rotates frame ``r`` (3, 3) towards ``r_target``."""
    return 0.5 * (_cross(r[:, 0], r_target[:, 0]) + _cross(r[:, 1], r_target[:, 1]) + _cross(r[:, 2], r_target[:, 2]))


class InspectionEnv(MujocoEnv):
    """Gymnasium env ``skillweave/Inspection-v0``; see the module docstring for the task and the spaces.

    ``reset(seed=s)`` draws the layout (and the parts' motion) from ``s``; ``options={"parts_xy": (4, 2)}``
    fixes the parts' centres and ``options={"start": (3,)}`` the camera's start position.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012 (Gymnasium's convention)

    def __init__(self, config: InspectionConfig | None = None, render_mode: str | None = None, **kwargs: Any):
        if kwargs and config is not None:
            raise InvalidInputError("pass either an InspectionConfig or keyword settings, not both")
        known = {f.name for f in fields(InspectionConfig)}
        bad = sorted(set(kwargs) - known)
        if bad:
            raise InvalidInputError(f"unknown InspectionConfig field(s) {bad}; choose from {sorted(known)}")
        cfg = config or InspectionConfig(**kwargs)
        self.config = cfg
        self.render_mode = render_mode
        self.model = copy.deepcopy(_compiled_model())
        self.data = mujoco.MjData(self.model)
        self._ik_data = mujoco.MjData(self.model)  # scratch kinematics for the IK iterations
        m = self.model
        # znear is a fraction of the model's extent (walls and floor make it metres): 1 cm from the camera
        # keeps the tops of the parts in view when the camera is close above them.
        m.vis.map.znear = 0.01 / m.stat.extent
        self.n_substeps = max(1, round(1.0 / (cfg.control_hz * m.opt.timestep)))
        # No contact can happen: the parts have no collision geometry and the workspace box keeps the hand
        # 5 cm above the table, so collision detection (40 % of the physics time) is switched off.
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        joints = [m.joint(f"robot0_joint{i + 1}").id for i in range(N_JOINTS)]
        self.arm_qpos_idx = np.array([m.jnt_qposadr[j] for j in joints])
        self.arm_dof_idx = np.array([m.jnt_dofadr[j] for j in joints])
        self.finger_qpos_idx = np.array([m.jnt_qposadr[m.joint(f"gripper0_finger_joint{i}").id] for i in (1, 2)])
        self.joint_low = m.jnt_range[joints, 0].copy()
        self.joint_high = m.jnt_range[joints, 1].copy()
        self.site = m.site("gripper0_grip_site").id
        self.part_mocap = np.array([m.body_mocapid[m.body(f"part{k}").id] for k in range(N_PARTS)])
        self._jacp = np.zeros((3, m.nv))
        self._jacr = np.zeros((3, m.nv))
        self.init_rendering()
        self._scene_opt = mujoco.MjvOption()
        # The downward wrist camera never sees the arm (checked in the tests), so the wrist view skips the robot's
        # meshes (group 0), a quarter of the render time; other views draw them.
        self._scene_opt.geomgroup[:] = [1, 1, 1, 0, 0, 0]
        self._wrist_opt = mujoco.MjvOption()
        self._wrist_opt.geomgroup[:] = [0, 1, 1, 0, 0, 0]
        self._wrist_opt.sitegroup[:] = 0
        self._scene_opt.sitegroup[:] = 0
        n = cfg.image_size
        self.workspace = np.array(WORKSPACE, dtype=np.float64)  # (3, 2) low, high per axis
        # bounds: the camera tracks a target inside the workspace box to millimetres; parts lie in its x-y
        # box (checked at reset) plus their circles' radii, on the table top (z = TABLE_Z)
        margin = 0.05
        part_low = np.tile(np.append(self.workspace[:2, 0] - margin, TABLE_Z - 0.01), (N_PARTS, 1))
        part_high = np.tile(np.append(self.workspace[:2, 1] + margin, TABLE_Z + 0.01), (N_PARTS, 1))
        spaces: dict[str, gym.Space] = {
            "eef_pos": gym.spaces.Box(self.workspace[:, 0] - margin, self.workspace[:, 1] + margin, (3,), np.float64),
            "n_visited": gym.spaces.Box(0.0, float(N_PARTS), (1,), np.float64),
            "parts": gym.spaces.Box(part_low, part_high, (N_PARTS, 3), np.float64),
        }
        if cfg.render:
            spaces["image"] = gym.spaces.Box(0, 255, (n, n, 3), np.uint8)
        self.observation_space = gym.spaces.Dict(spaces)
        self.action_space = gym.spaces.Box(-cfg.max_step, cfg.max_step, (3,), np.float64)
        # the layout and motion of one episode (set by reset)
        self.centres = np.zeros((N_PARTS, 2))
        self.radii = np.zeros(N_PARTS)
        self.omegas = np.zeros(N_PARTS)
        self.phases = np.zeros(N_PARTS)
        self.target = np.zeros(3)
        self.r_target = np.eye(3)
        self.n_visited = 0
        self._steps = 0

    # -- the parts ----------------------------------------------------------------------------------------
    def part_positions(self, step: int | None = None) -> np.ndarray:
        """array (4, 3): the parts' positions on the table top at control step ``step`` (default: now)."""
        t = (self._steps if step is None else step) / self.config.control_hz
        a = self.phases + self.omegas * t
        xy = self.centres + self.radii[:, None] * np.stack([np.cos(a), np.sin(a)], axis=1)
        return np.concatenate([xy, np.full((N_PARTS, 1), TABLE_Z)], axis=1)

    def inspection_points(self) -> np.ndarray:
        """array (4, 3): the points the camera must come within ``visit_radius`` of (above each part)."""
        return self.part_positions() + np.array([0.0, 0.0, self.config.inspect_height])

    def eef_pos(self) -> np.ndarray:
        """array (3,): the camera (= grip site) position."""
        return self.data.site_xpos[self.site].copy()

    def draw_layout(self, rng: np.random.Generator) -> np.ndarray:
        """array (4, 2): part centres drawn as reset draws them (uniform in the part region, separated)."""
        cfg = self.config
        r_max = 0.04 if cfg.moving else 0.0
        lo = np.array([PART_REGION[0][0], PART_REGION[1][0]]) + r_max
        hi = np.array([PART_REGION[0][1], PART_REGION[1][1]]) - r_max
        for _ in range(10_000):
            c = rng.uniform(lo, hi, (N_PARTS, 2))
            d = np.linalg.norm(c[:, None] - c[None], axis=-1) + np.eye(N_PARTS)
            if d.min() >= cfg.min_separation + r_max:
                return c
        raise InvalidInputError(
            f"no layout with min_separation={cfg.min_separation} fits the part region {PART_REGION}"
        )

    _draw_layout = draw_layout  # the name the first experiment draft calls

    # -- IK -----------------------------------------------------------------------------------------------
    def solve_ik(self, target: np.ndarray, q0: np.ndarray, iters: int = 4, damping: float = 0.03) -> np.ndarray:
        """array (7,): joint positions that put the grip site at ``target`` (3,) with orientation ``r_target``,
        by damped least squares from ``q0`` (7,), with a null-space pull towards :data:`HOME_Q`."""
        m, d = self.model, self._ik_data
        q = np.asarray(q0, dtype=np.float64).copy()
        d.qpos[:] = self.data.qpos
        for _ in range(iters):
            d.qpos[self.arm_qpos_idx] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            err = np.concatenate([target - d.site_xpos[self.site],
                                  _rotation_error(d.site_xmat[self.site].reshape(3, 3), self.r_target)])
            if err @ err < 2.5e-7:  # 0.5 mm / 0.5 mrad: below what the servos track
                break
            mujoco.mj_jacSite(m, d, self._jacp, self._jacr, self.site)
            jac = np.vstack([self._jacp[:, self.arm_dof_idx], self._jacr[:, self.arm_dof_idx]])
            jjt = jac @ jac.T + damping**2 * np.eye(6)
            # vector right-hand sides only: LAPACK's matrix solves are far slower for these tiny systems
            dq = jac.T @ np.linalg.solve(jjt, err)
            z = 0.05 * (HOME_Q - q)
            dq += z - jac.T @ np.linalg.solve(jjt, jac @ z)
            q = np.clip(q + dq, self.joint_low, self.joint_high)
        return q

    # -- snapshots: MujocoEnv.snapshot / restore -----------------------------------------------------------
    def episode_state(self) -> dict[str, np.ndarray]:
        """The episode's layout, motion, IK target and progress."""
        return {"centres": self.centres.copy(), "radii": self.radii.copy(),
                "omegas": self.omegas.copy(), "phases": self.phases.copy(), "target": self.target.copy(),
                "r_target": self.r_target.copy(), "n_visited": np.array([self.n_visited]),
                "steps": np.array([self._steps])}

    def set_episode_state(self, snap: dict[str, np.ndarray]) -> None:
        for k in ("centres", "radii", "omegas", "phases", "target", "r_target"):
            setattr(self, k, np.array(snap[k], dtype=np.float64))
        self.n_visited = int(snap["n_visited"][0])
        self._steps = int(snap["steps"][0])

    # -- Gymnasium API ------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        options = self.begin_reset(seed, options)
        rng = self.np_random
        cfg = self.config
        self.centres = self.draw_layout(rng)
        if "parts_xy" in options:
            c = np.asarray(options["parts_xy"], dtype=np.float64)
            if c.shape != (N_PARTS, 2) or not np.isfinite(c).all():
                raise InvalidInputError(f"options['parts_xy'] must be finite (4, 2), got shape {c.shape}")
            lo, hi = self.workspace[:2, 0], self.workspace[:2, 1]
            if ((c < lo) | (c > hi)).any():
                raise InvalidInputError(
                    f"options['parts_xy'] {c.tolist()} leaves the reachable box x in {WORKSPACE[0]}, "
                    f"y in {WORKSPACE[1]}"
                )
            self.centres = c
        if cfg.moving:
            self.radii = rng.uniform(0.025, 0.04, N_PARTS)
            speed = cfg.motion_speed * rng.uniform(0.6, 1.0, N_PARTS)
            self.omegas = rng.choice([-1.0, 1.0], N_PARTS) * speed / self.radii
        else:
            self.radii = np.zeros(N_PARTS)
            self.omegas = np.zeros(N_PARTS)
        self.phases = rng.uniform(-np.pi, np.pi, N_PARTS)
        start = np.array([-0.2, 0.0, TABLE_Z + START_HEIGHT]) + np.concatenate(
            [rng.uniform(-1, 1, 2) * cfg.start_spread, [0.0]])
        if "start" in options:
            start = np.asarray(options["start"], dtype=np.float64)
            if start.shape != (3,) or not np.isfinite(start).all():
                raise InvalidInputError(f"options['start'] must be 3 finite numbers, got {start}")
        self.target = np.clip(start, self.workspace[:, 0], self.workspace[:, 1])
        # keep the home pose's downward orientation
        self._ik_data.qpos[:] = self.data.qpos
        self._ik_data.qpos[self.arm_qpos_idx] = HOME_Q
        mujoco.mj_kinematics(self.model, self._ik_data)
        self.r_target = self._ik_data.site_xmat[self.site].reshape(3, 3).copy()
        q0 = self.solve_ik(self.target, HOME_Q, iters=60)
        self.data.qpos[self.arm_qpos_idx] = q0
        self.data.qpos[self.finger_qpos_idx] = [0.04, -0.04]
        self.data.ctrl[:N_JOINTS] = q0
        self.data.ctrl[N_JOINTS : N_JOINTS + 2] = [0.04, -0.04]
        self.n_visited = 0
        self._steps = 0
        self._place_parts()
        mujoco.mj_forward(self.model, self.data)
        self._update_visits()
        return self._obs(), self._info()

    def step(self, action: np.ndarray):
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (3,) or not np.isfinite(a).all():
            raise InvalidInputError(f"action must be 3 finite numbers (an end-effector displacement, m), got {a}")
        norm = float(np.linalg.norm(a))
        if norm > self.config.max_step:
            a = a * (self.config.max_step / norm)
        self.target = np.clip(self.target + a, self.workspace[:, 0], self.workspace[:, 1])
        self.data.ctrl[:N_JOINTS] = self.solve_ik(self.target, self.data.ctrl[:N_JOINTS])
        self._steps += 1
        self._place_parts()
        mujoco.mj_step(self.model, self.data, nstep=self.n_substeps)
        mujoco.mj_forward(self.model, self.data)  # observations and the visit test see the state after the step
        self._update_visits()
        success = self.n_visited == N_PARTS
        truncated = self._steps >= self.config.max_steps and not success
        return self._obs(), float(success), success, truncated, self._info()

    def _place_parts(self) -> None:
        self.data.mocap_pos[self.part_mocap] = self.part_positions()

    def _update_visits(self) -> None:
        if self.n_visited < N_PARTS:
            d = np.linalg.norm(self.eef_pos() - self.inspection_points()[self.n_visited])
            if d < self.config.visit_radius:
                self.n_visited += 1

    def _info(self) -> dict[str, Any]:
        return {"success": self.n_visited == N_PARTS, "parts": self.part_positions(),
                "n_visited": self.n_visited, "steps": self._steps}

    def _obs(self) -> dict[str, np.ndarray]:
        obs: dict[str, np.ndarray] = {
            "eef_pos": self.eef_pos(),
            "n_visited": np.array([float(self.n_visited)]),
            "parts": self.part_positions(),
        }
        if self.config.render:
            obs["image"] = self.render_camera()
        return obs

    # -- rendering ----------------------------------------------------------------------------------------
    def render_camera(self, size: int | None = None, camera: str = CAMERA, with_robot: bool = False) -> np.ndarray:
        """array (size, size, 3) uint8: an RGB frame from ``camera`` (the wrist camera by default; it skips the
        robot's meshes unless ``with_robot``)."""
        renderer = self.renderer(size or self.config.image_size)
        opt = self._wrist_opt if camera == CAMERA and not with_robot else self._scene_opt
        renderer.update_scene(self.data, camera=camera, scene_option=opt)
        return renderer.render()  # a new array each call

    def render(self) -> np.ndarray:
        """A 128 px frame of the table from the top-down overview camera."""
        return self.render_camera(128, camera=OVERVIEW)
