"""Gear assembly (thesis §3.4.2) in plain MuJoCo: a Franka Panda picks a compound gear and inserts it on a peg.

The scene is assembled from robosuite's Panda arm, Panda gripper and table MJCF models (robosuite only
generates the XML; simulation and rendering use plain ``mujoco``, which renders far faster than a
robosuite environment — see ``docs/gear-assembly.md``). The peg stands on a fixture plate bolted to the
table at a randomised position (the thesis held it in the PR2's other hand).

Physics that makes the insertion hard: the gear is a hollow compound gear (16-segment rings, hole radius
7.5 mm) and the peg a cylinder of radius 7.0 mm, so the radial clearance is 0.5 mm with a 1 mm x 1.5 mm
frustum chamfer as the only lead-in. The gear is placed in a tray region; a grasp closing on the hub centres it along
the closing axis by pushing it across the table, but along the finger-pad axis the hub is held wherever it
was, so the grasp offset is set by contact and sliding, not by a constant added to a pose.

Actions: ``Box(8)``: seven absolute joint position targets (rad, tracked by the arm's position servos with
gravity compensation) and a gripper command in [-1, 1] (-1 open, +1 close). Control runs at 20 Hz.
"""

from __future__ import annotations

import functools
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")
import mujoco

from skillweave.core.episode import STATE, image_key
from skillweave.core.validation import InvalidInputError
from skillweave.envs.mujoco_env import CameraRig, MujocoEnv

N_JOINTS = 7
HOME_Q = np.array([0.0, 0.2, 0.0, -2.2, 0.0, 2.4, np.pi / 4])
TABLE_Z = 0.80  # table top height (m)
GEAR_NOMINAL_XY = np.array([-0.02, -0.16])  # tray centre, world frame
PEG_NOMINAL_XY = np.array([0.04, 0.14])
HOLE_RADIUS = 0.0075
# A sliding fit as on a real gear bore: 0.5 mm radial clearance and a 1 mm x 1.5 mm chamfer, so the
# lead-in the open-loop insert can rely on is about 1.5 mm (a 1.5 mm clearance and 3 mm chamfer let it
# capture ~4 mm grasp offsets, half the physical ones).
PEG_RADIUS = 0.0070
PEG_HALF_LEN = 0.00975  # half-height of the peg's cylindrical shank
CHAMFER = (0.0060, 0.0015)  # top radius and height of the frustum chamfer on the peg tip
PLATE_HALF_Z = 0.006
PEG_TOP_ABOVE_PLATE = 2 * PEG_HALF_LEN + CHAMFER[1]
SEATED_TOL = 0.014  # the gear base within this of the plate (and centred) counts as seated
SEATED_LATERAL = 0.0025
PLATE_HALF = np.array([0.04, 0.04, 0.006])
GEAR_DISC = (HOLE_RADIUS, 0.030, 0.004)  # inner radius, outer radius, half-thickness
GEAR_HUB = (HOLE_RADIUS, 0.018, 0.010)
CAMERAS = ("head", "wrist")


@dataclass(frozen=True)
class GearAssemblyConfig:
    """Scene and task settings.

    Args:
        image_size: square camera resolution in pixels.
        cameras: cameras rendered into observations (subset of ``("head", "wrist")``).
        control_hz: control frequency; each step runs ``1 / (control_hz * 0.002)`` physics steps.
        max_steps: episode step cap (truncation).
        gear_spread: half-widths (x, y) in m of the tray region the gear is placed in, uniformly.
        peg_spread: half-widths (x, y) in m of the fixture's placement around its nominal position.
        q0_noise: uniform noise (rad) on the initial joint configuration.
        render: whether observations carry images (scripted checks can switch them off).
    """

    image_size: int = 64
    cameras: tuple[str, ...] = CAMERAS
    control_hz: float = 20.0
    max_steps: int = 400
    gear_spread: tuple[float, float] = (0.010, 0.010)
    peg_spread: tuple[float, float] = (0.03, 0.03)
    q0_noise: float = 0.03
    render: bool = True


def _ring(parent: ET.Element, name: str, ri: float, ro: float, hz: float, z: float, rgba: str, n: int = 16):
    """A hollow cylinder as n boxes; inscribed inner radius ri (MuJoCo has no concave primitives)."""
    half_t = ro * np.tan(np.pi / n) * 1.02
    rm = 0.5 * (ri + ro)
    for k in range(n):
        a = 2 * np.pi * k / n
        ET.SubElement(
            parent,
            "geom",
            name=f"{name}{k}",
            type="box",
            size=f"{(ro - ri) / 2:.5f} {half_t:.5f} {hz:.5f}",
            pos=f"{rm * np.cos(a):.5f} {rm * np.sin(a):.5f} {z:.5f}",
            euler=f"0 0 {a:.5f}",
            rgba=rgba,
            friction="0.6 0.005 0.0001",
            density="1100",
            condim="4",
            solref="0.004 1",
            group="2",
        )


def _look_at(pos, target, up=(0.0, 0.0, 1.0)) -> str:
    """MJCF ``xyaxes`` of a camera at ``pos`` looking at ``target`` (cameras look along their -z)."""
    f = np.asarray(target, float) - np.asarray(pos, float)
    f /= np.linalg.norm(f)
    x = np.cross(f, up)
    x /= np.linalg.norm(x)
    y = np.cross(x, f)
    return " ".join(f"{v:.4f}" for v in [*x, *y])


@functools.lru_cache(maxsize=1)
def scene_xml() -> str:
    """The MJCF of the whole scene (robosuite Panda + gripper + table, our gear, fixture and cameras)."""
    import logging

    logging.getLogger("robosuite_logs").setLevel(logging.ERROR)
    from robosuite.models.arenas import TableArena
    from robosuite.models.grippers import gripper_factory
    from robosuite.models.robots import Panda
    from robosuite.models.tasks import ManipulationTask

    robot = Panda(idn=0)
    robot.add_gripper(gripper_factory("PandaGripper", idn=0))
    arena = TableArena(table_full_size=(0.8, 0.8, 0.05), table_offset=(0, 0, TABLE_Z))
    robot.set_base_xpos([-0.56, 0.0, 0.912])
    task = ManipulationTask(mujoco_arena=arena, mujoco_robots=[robot], mujoco_objects=[])
    root = ET.fromstring(task.get_xml())

    # Position servos + gravity compensation stand in for robosuite's JOINT_POSITION controller (and run in C).
    act = root.find("actuator")
    kp = [1500, 1500, 1200, 1200, 600, 400, 200]
    for i, m in enumerate([m for m in act.findall("motor")]):
        j = m.get("joint")
        jrange = root.find(f".//joint[@name='{j}']").get("range")
        act.remove(m)
        ET.SubElement(
            act, "position", name=f"servo_j{i + 1}", joint=j, kp=str(kp[i]), dampratio="1.0",
            ctrlrange=jrange, forcerange=m.get("ctrlrange"),
        )
    # keep the servos first in ctrl order
    servos = act.findall("position")
    for s in servos:
        act.remove(s)
    for s in [s for s in servos if s.get("name").startswith("servo")] + [
        s for s in servos if not s.get("name").startswith("servo")
    ]:
        act.append(s)
    for b in root.iter("body"):
        if b.get("name", "").startswith(("robot0_", "gripper0_")):
            b.set("gravcomp", "1")
    # A firm grip (≈ 35 N per finger on the hub, within the real Panda hand's 70 N; robosuite's 1000 N/m gives ≈ 12 N
    # on the hub) so that the held gear does not pivot freely when it meets the peg. The fingers stay unsaturated
    # springs, so closing still centres the hub along the closing axis.
    for s in act.findall("position"):
        if s.get("name", "").startswith("gripper0_"):
            s.set("kp", "3000")
            s.set("forcerange", "-70 70")

    visual = root.find("visual")
    if visual is None:
        visual = ET.SubElement(root, "visual")
    for tag in ("global", "quality", "map"):
        for el in visual.findall(tag):
            visual.remove(el)
    ET.SubElement(visual, "global", offwidth="128", offheight="128")
    ET.SubElement(visual, "quality", shadowsize="0", offsamples="0")
    ET.SubElement(visual, "map", znear="0.01")
    for light in root.iter("light"):
        light.set("castshadow", "false")
    for mat in root.iter("material"):
        mat.set("reflectance", "0")

    # Render the robot with its collision meshes (15k triangles instead of 135k): software GL is the bottleneck.
    for b in root.iter("body"):
        if not b.get("name", "").startswith(("robot0_", "gripper0_")):
            continue
        for g in b.findall("geom"):
            if g.get("contype") == "0" and g.get("conaffinity") == "0":
                g.set("group", "3")
            else:
                g.set("group", "0")
                finger = "finger" in g.get("name", "")
                g.set("rgba", "0.25 0.25 0.28 1" if finger else "0.85 0.85 0.87 1")
                for attr in ("material",):
                    g.attrib.pop(attr, None)
    for g in root.iter("geom"):
        if g.get("name") == "table_collision":
            g.set("group", "4")

    world = root.find("worldbody")
    # The fixture: a plate with the peg, repositioned per episode through model.body_pos.
    fixture = ET.SubElement(world, "body", name="fixture", pos=f"{PEG_NOMINAL_XY[0]} {PEG_NOMINAL_XY[1]} {TABLE_Z}")
    ET.SubElement(fixture, "geom", name="plate", type="box", size=" ".join(map(str, PLATE_HALF)),
                  pos=f"0 0 {PLATE_HALF[2]}", rgba="0.25 0.25 0.3 1", group="2")
    zc = 2 * PLATE_HALF[2] + PEG_HALF_LEN
    ET.SubElement(fixture, "geom", name="peg", type="cylinder", size=f"{PEG_RADIUS} {PEG_HALF_LEN}",
                  pos=f"0 0 {zc}", rgba="0.9 0.8 0.1 1", friction="0.3 0.005 0.0001", group="2")
    # A frustum chamfer (convex mesh) on the tip: the only lead-in the insertion gets.
    ring = [(r * np.cos(a), r * np.sin(a), z) for r, z in ((PEG_RADIUS, 0.0), (CHAMFER[0], CHAMFER[1]))
            for a in np.linspace(0, 2 * np.pi, 16, endpoint=False)]
    asset = root.find("asset")
    ET.SubElement(asset, "mesh", name="peg_chamfer", vertex=" ".join(f"{v:.5f}" for p in ring for v in p))
    ET.SubElement(fixture, "geom", name="peg_tip", type="mesh", mesh="peg_chamfer",
                  pos=f"0 0 {zc + PEG_HALF_LEN}", rgba="0.9 0.8 0.1 1", friction="0.3 0.005 0.0001", group="2")
    ET.SubElement(fixture, "site", name="peg_top", pos=f"0 0 {2 * PLATE_HALF[2] + PEG_TOP_ABOVE_PLATE}",
                  size="0.002")
    # The gear: disc with teeth-coloured rim and a hub on top, both hollow.
    gear = ET.SubElement(world, "body", name="gear", pos=f"{GEAR_NOMINAL_XY[0]} {GEAR_NOMINAL_XY[1]} {TABLE_Z}")
    ET.SubElement(gear, "freejoint", name="gear_free")
    # robosuite's compiler only counts group-0 geoms for inertia, so the gear's is explicit (≈ 45 g of nylon)
    ET.SubElement(gear, "inertial", pos="0 0 0.009", mass="0.045", diaginertia="1.2e-5 1.2e-5 2.0e-5")
    _ring(gear, "gear_disc", GEAR_DISC[0], GEAR_DISC[1], GEAR_DISC[2], GEAR_DISC[2], "0.2 0.5 0.9 1", n=16)
    _ring(gear, "gear_hub", GEAR_HUB[0], GEAR_HUB[1], GEAR_HUB[2], 2 * GEAR_DISC[2] + GEAR_HUB[2],
          "0.9 0.3 0.2 1", n=16)
    ET.SubElement(gear, "site", name="gear_centre", pos="0 0 0", size="0.002")

    head_pos = [0.36, 0.0, 1.12]
    ET.SubElement(world, "camera", name="head", pos=" ".join(map(str, head_pos)),
                  xyaxes=_look_at(head_pos, [-0.04, 0.0, 0.80]), fovy="60")
    # The wrist camera looks past the fingers at the gear and peg from the side (the pad axis is horizontal
    # in its image, so the grasp offset that matters for insertion is visible).
    eef = root.find(".//body[@name='gripper0_eef']")
    ET.SubElement(eef, "camera", name="wrist", pos="0.10 0 -0.05",
                  xyaxes=_look_at([0.10, 0, -0.05], [0, 0, 0.05], up=[-1, 0, 0]), fovy="55")
    return ET.tostring(root, encoding="unicode")


class GearAssemblyEnv(MujocoEnv):
    """Gymnasium env ``skillweave/GearAssembly-v0``.

    Observation (a ``Dict``):
        ``observation.state``: float32 (16,): joint positions (7), joint velocities (7), finger positions (2).
        ``observation.images.head`` / ``observation.images.wrist``: uint8 (H, W, 3).
        ``gear_pose`` / ``peg_pose``: float32 (7,) position + wxyz quaternion (scripted experts, evaluation).
    Reward: 1 on success (gear seated on the peg), else 0. ``terminated`` on success.

    Both camera frames of an observation come from one :class:`~skillweave.envs.mujoco_env.CameraRig` pass.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}  # noqa: RUF012 (Gymnasium's convention)

    def __init__(self, config: GearAssemblyConfig | None = None, render_mode: str | None = None, **kwargs: Any):
        cfg = config or GearAssemblyConfig(**kwargs)
        if kwargs and config is not None:
            raise InvalidInputError("pass either a GearAssemblyConfig or keyword settings, not both")
        bad = [c for c in cfg.cameras if c not in CAMERAS]
        if bad:
            raise InvalidInputError(f"unknown camera(s) {bad}; choose from {CAMERAS}")
        if not 16 <= cfg.image_size <= 128:
            raise InvalidInputError(f"image_size must be in [16, 128], got {cfg.image_size}")
        self.config = cfg
        self.render_mode = render_mode
        self.model = mujoco.MjModel.from_xml_string(scene_xml())
        self.data = mujoco.MjData(self.model)
        self.n_substeps = round(1.0 / (cfg.control_hz * self.model.opt.timestep))
        m = self.model
        self.arm_qpos_idx = np.array([m.jnt_qposadr[m.joint(f"robot0_joint{i + 1}").id] for i in range(7)])
        self.arm_dof_idx = np.array([m.jnt_dofadr[m.joint(f"robot0_joint{i + 1}").id] for i in range(7)])
        self.finger_qpos_idx = np.array(
            [m.jnt_qposadr[m.joint(f"gripper0_finger_joint{i}").id] for i in (1, 2)]
        )
        self.gear_qpos_adr = m.jnt_qposadr[m.joint("gear_free").id]
        self.gear_body = m.body("gear").id
        self.fixture_body = m.body("fixture").id
        self.grip_site = m.site("gripper0_grip_site").id
        self.peg_top_site = m.site("peg_top").id
        self.joint_low = m.jnt_range[[m.joint(f"robot0_joint{i + 1}").id for i in range(7)], 0].copy()
        self.joint_high = m.jnt_range[[m.joint(f"robot0_joint{i + 1}").id for i in range(7)], 1].copy()
        self.gear_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] == self.gear_body}
        self.pad_geoms = {m.geom(f"gripper0_finger{i}_pad_collision").id for i in (1, 2)}
        self.finger_geoms = self.pad_geoms | {m.geom(f"gripper0_finger{i}_collision").id for i in (1, 2)}
        self._finger1_geoms = {m.geom("gripper0_finger1_pad_collision").id, m.geom("gripper0_finger1_collision").id}
        self.robot_geoms = {
            g for g in range(m.ngeom)
            if m.body(m.geom_bodyid[g]).name.startswith(("robot0_", "gripper0_"))
            and m.geom_contype[g] + m.geom_conaffinity[g] > 0
        }
        self.static_geoms = {m.geom(n).id for n in ("table_collision", "plate", "peg", "peg_tip")}
        # contact → finger lookups: which geoms are the gear's, and which finger (0, 1) a geom belongs to
        self._is_gear = np.zeros(m.ngeom, bool)
        self._is_gear[list(self.gear_geoms)] = True
        self._finger_of = np.full(m.ngeom + 1, -1)  # the extra entry: "no other geom"
        self._finger_of[list(self.finger_geoms)] = 1
        self._finger_of[list(self._finger1_geoms)] = 0
        self.init_rendering()
        self._rig: CameraRig | None = None  # the observation's cameras, made on the first rendered observation
        self._scene_opt = mujoco.MjvOption()
        self._scene_opt.geomgroup[:] = [1, 1, 1, 0, 0, 0]  # robot drawn from its collision meshes (group 0)
        self._scene_opt.sitegroup[:] = 0
        n = cfg.image_size
        spaces: dict[str, gym.Space] = {
            STATE: gym.spaces.Box(-np.inf, np.inf, (16,), np.float32),
            "gear_pose": gym.spaces.Box(-np.inf, np.inf, (7,), np.float32),
            "peg_pose": gym.spaces.Box(-np.inf, np.inf, (7,), np.float32),
        }
        if cfg.render:
            for c in cfg.cameras:
                spaces[image_key(c)] = gym.spaces.Box(0, 255, (n, n, 3), np.uint8)
        self.observation_space = gym.spaces.Dict(spaces)
        low = np.concatenate([self.joint_low, [-1.0]]).astype(np.float32)
        high = np.concatenate([self.joint_high, [1.0]]).astype(np.float32)
        self.action_space = gym.spaces.Box(low, high, dtype=np.float32)
        self._steps = 0
        self._gripper_cmd = -1.0

    # -- state helpers ---------------------------------------------------------------------------------------
    @property
    def q(self) -> np.ndarray:
        """array, shape (7,): arm joint positions."""
        return self.data.qpos[self.arm_qpos_idx].copy()

    def gear_pos(self) -> np.ndarray:
        return self.data.xpos[self.gear_body].copy()

    def peg_xy(self) -> np.ndarray:
        return self.model.body_pos[self.fixture_body, :2].copy()

    def grip_pos(self) -> np.ndarray:
        return self.data.site_xpos[self.grip_site].copy()

    def fingers_touching_gear(self) -> tuple[bool, bool]:
        """Whether finger 1 / finger 2 are in contact with the gear."""
        c = self.data.contact
        g1, g2 = c.geom1, c.geom2
        a, b = self._is_gear[g1], self._is_gear[g2]
        other = np.where(a & ~b, g2, np.where(b & ~a, g1, -1))  # the non-gear geom of a gear contact
        finger = self._finger_of[other]
        return bool((finger == 0).any()), bool((finger == 1).any())

    def gear_in_hand(self) -> bool:
        """Both fingers touch the gear and it is off the table."""
        a, b = self.fingers_touching_gear()
        return bool(a and b and self.gear_pos()[2] > TABLE_Z + 0.01)

    def grasp_offset(self) -> np.ndarray:
        """array, shape (2,): gear centre minus grip site, horizontal (m)."""
        return (self.gear_pos() - self.grip_pos())[:2]

    def inserted(self) -> bool:
        """The gear sits on the peg: hole around the peg axis and the gear low on it."""
        g = self.gear_pos()
        lateral = np.linalg.norm(g[:2] - self.peg_xy())
        return bool(lateral < SEATED_LATERAL and g[2] < TABLE_Z + 2 * PLATE_HALF[2] + SEATED_TOL)

    def gear_near_peg(self, radius: float = 0.05, height: float = 0.12) -> bool:
        g = self.gear_pos()
        return bool(np.linalg.norm(g[:2] - self.peg_xy()) < radius and g[2] < TABLE_Z + height)

    # -- snapshots (identical start states across methods): MujocoEnv.snapshot / restore -------------------
    def episode_state(self) -> dict[str, np.ndarray]:
        """The fixture pose, the gripper command and the step count."""
        return {"fixture": self.model.body_pos[self.fixture_body].copy(),
                "gripper": np.array([self._gripper_cmd]), "steps": np.array([self._steps])}

    def set_episode_state(self, snap: dict[str, np.ndarray]) -> None:
        self.model.body_pos[self.fixture_body] = snap["fixture"]
        self._gripper_cmd = float(snap["gripper"][0])
        self._steps = int(snap["steps"][0])

    # -- Gymnasium API ---------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        options = self.begin_reset(seed, options)
        rng = self.np_random
        cfg = self.config
        peg = PEG_NOMINAL_XY + rng.uniform(-1, 1, 2) * np.asarray(cfg.peg_spread)
        gear = GEAR_NOMINAL_XY + rng.uniform(-1, 1, 2) * np.asarray(cfg.gear_spread)
        if "peg_xy" in options:
            peg = np.asarray(options["peg_xy"], dtype=float)
        if "gear_xy" in options:
            gear = np.asarray(options["gear_xy"], dtype=float)
        self.model.body_pos[self.fixture_body, :2] = peg
        a = self.gear_qpos_adr
        self.data.qpos[a : a + 3] = [gear[0], gear[1], TABLE_Z + 0.0005]
        yaw = rng.uniform(-np.pi, np.pi)
        self.data.qpos[a + 3 : a + 7] = [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
        q0 = HOME_Q + rng.uniform(-1, 1, 7) * cfg.q0_noise
        self.data.qpos[self.arm_qpos_idx] = q0
        self.data.qpos[self.finger_qpos_idx] = [0.04, -0.04]
        self.data.ctrl[:7] = q0
        self.data.ctrl[7:9] = [0.04, -0.04]
        self._gripper_cmd = -1.0
        self._steps = 0
        mujoco.mj_forward(self.model, self.data)
        # let the gear settle on the table
        mujoco.mj_step(self.model, self.data, nstep=50)
        return self._obs(), self._info()

    def step(self, action: np.ndarray):
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (8,) or not np.isfinite(a).all():
            raise InvalidInputError(f"action must be 8 finite numbers (7 joint targets + gripper), got {a}")
        self.data.ctrl[:7] = np.clip(a[:7], self.joint_low, self.joint_high)
        self._gripper_cmd = float(np.clip(a[7], -1, 1))
        w = 0.04 * (1 - self._gripper_cmd) / 2  # +1 → closed, -1 → 4 cm per finger
        self.data.ctrl[7:9] = [w, -w]
        mujoco.mj_step(self.model, self.data, nstep=self.n_substeps)
        self._steps += 1
        success = self.inserted()
        truncated = self._steps >= self.config.max_steps
        return self._obs(), float(success), success, truncated, self._info(success)

    def _info(self, success: bool | None = None) -> dict[str, Any]:
        return {
            "success": self.inserted() if success is None else success,
            "gear_in_hand": self.gear_in_hand(),
            "grasp_offset": self.grasp_offset(),
            "steps": self._steps,
        }

    def _obs(self) -> dict[str, np.ndarray]:
        d = self.data
        state = np.concatenate([d.qpos[self.arm_qpos_idx], d.qvel[self.arm_dof_idx], d.qpos[self.finger_qpos_idx]])
        obs: dict[str, np.ndarray] = {
            STATE: state.astype(np.float32),
            "gear_pose": np.concatenate([d.xpos[self.gear_body], d.xquat[self.gear_body]]).astype(np.float32),
            "peg_pose": np.concatenate(
                [d.site_xpos[self.peg_top_site], [1.0, 0.0, 0.0, 0.0]]
            ).astype(np.float32),
        }
        if self.config.render and self.config.cameras:
            if self._rig is None:
                self._rig = CameraRig(self.model, self.config.cameras, self.config.image_size, self._scene_opt)
            for c, frame in zip(self.config.cameras, self._rig.render(self.data), strict=True):
                obs[image_key(c)] = frame
        return obs

    def render_camera(self, camera: str, size: int | None = None) -> np.ndarray:
        """array, shape (size, size, 3) uint8: an RGB frame from ``camera`` (the same pixels an observation
        of that size holds)."""
        renderer = self.renderer(size or self.config.image_size)
        renderer.update_scene(self.data, camera=camera, scene_option=self._scene_opt)
        return renderer.render()  # a new array each call

    def render(self):
        return self.render_camera("head", 128)

    def close(self) -> None:
        super().close()
        if self._rig is not None:
            self._rig.close()
            self._rig = None
