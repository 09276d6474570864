"""What every MuJoCo environment here shares: snapshots, renderers, and a rig that renders several cameras.

:class:`MujocoEnv` is a Gymnasium env over one ``MjModel`` / ``MjData`` pair. It gives snapshots of the
full integration state plus whatever episode settings a subclass adds (:meth:`MujocoEnv.episode_state`,
:meth:`MujocoEnv.set_episode_state`), a deep copy through them (renderers hold GL contexts, so a copy
gets its own), the reset preamble, and a cache of ``mujoco.Renderer``: one for the observation size,
one for any other.

:class:`CameraRig` renders the cameras of an observation with one GL context and one scene (one context
switch per observation) and leaves out of each camera's scene the geoms whose bounding spheres lie wholly
outside its view frustum. A geom outside the frustum draws no fragment, so the frames are the same, pixel
for pixel, as one ``mujoco.Renderer.render`` per camera; the draw calls saved are a third of the cost of a
small frame under software GL. Every frame is drawn at the buffer's origin: a viewport offset changes the
rasteriser's sub-pixel rounding, and so a pixel or two of a frame drawn beside another.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: it fixes the GL backend then
import mujoco
from mujoco.rendering.classic import gl_context  # the GL backend mujoco.Renderer uses

from skillweave.core.validation import InvalidInputError

_INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION


class MujocoEnv(gym.Env):
    """Base of the MuJoCo environments: subclasses set ``self.model``, ``self.data``, ``self.config`` and
    ``self.render_mode`` in ``__init__`` (then call :meth:`init_rendering`), and implement ``_obs``."""

    model: mujoco.MjModel
    data: mujoco.MjData
    config: Any

    def init_rendering(self) -> None:
        """Start with no renderer: GL contexts are made on the first frame (scripted runs never need one)."""
        self._renderers: dict[int, mujoco.Renderer] = {}

    def _obs(self) -> dict[str, np.ndarray]:
        raise NotImplementedError

    # -- snapshots -----------------------------------------------------------------------------------------
    def episode_state(self) -> dict[str, np.ndarray]:
        """What a snapshot holds beyond the physics (model edits, commands, counters); default nothing."""
        return {}

    def set_episode_state(self, snap: dict[str, np.ndarray]) -> None:
        """Restore what :meth:`episode_state` saved."""

    def snapshot(self) -> dict[str, np.ndarray]:
        """The full simulator state (``"physics"``) plus :meth:`episode_state`."""
        state = np.empty(mujoco.mj_stateSize(self.model, _INTEGRATION))
        mujoco.mj_getState(self.model, self.data, state, _INTEGRATION)
        return {"physics": state, **self.episode_state()}

    def restore(self, snap: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Restore a :meth:`snapshot`; returns the observation."""
        self.set_episode_state(snap)
        mujoco.mj_setState(self.model, self.data, snap["physics"], _INTEGRATION)
        mujoco.mj_forward(self.model, self.data)
        return self._obs()

    def __deepcopy__(self, memo: dict[int, Any]) -> MujocoEnv:
        new = type(self)(copy.deepcopy(self.config), self.render_mode)  # type: ignore[call-arg]
        new.restore(self.snapshot())
        return new

    # -- reset -------------------------------------------------------------------------------------------
    def begin_reset(self, seed: int | None, options: dict[str, Any] | None) -> dict[str, Any]:
        """The start of every ``reset``: seed ``np_random``, reset the physics; returns the options (or {})."""
        gym.Env.reset(self, seed=seed)
        mujoco.mj_resetData(self.model, self.data)
        return options or {}

    # -- rendering -------------------------------------------------------------------------------------------
    def renderer(self, size: int) -> mujoco.Renderer:
        """The ``size``-px renderer: one kept for the observation size, one for whichever other size."""
        r = self._renderers.get(size)
        if r is None:
            for other in [k for k in self._renderers if k != self.config.image_size]:
                self._renderers.pop(other).close()
            r = self._renderers[size] = mujoco.Renderer(self.model, size, size)
        return r

    def close(self) -> None:
        while self._renderers:
            self._renderers.popitem()[1].close()


class CameraRig:
    """Renders fixed cameras of a model at one square size in one pass, culling geoms outside each view.

    Args:
        model: the model (the rig reads its cameras, geom bounds and visual settings).
        cameras: camera names, in the order :meth:`render` returns their frames.
        size: frame side in pixels.
        scene_option: the visualisation options every camera renders with; one of its geom groups must be
            hidden (culled geoms are moved to it while the scene is built).
    """

    def __init__(self, model: mujoco.MjModel, cameras: Sequence[str], size: int,
                 scene_option: mujoco.MjvOption) -> None:
        hidden = [g for g in range(len(scene_option.geomgroup)) if not scene_option.geomgroup[g]]
        if not hidden:
            raise InvalidInputError("CameraRig needs a hidden geom group in scene_option to cull into")
        self.model, self.size, self.option = model, int(size), scene_option
        self._hidden = hidden[-1]
        self._cams = []
        for name in cameras:
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            cam.fixedcamid = model.camera(name).id
            self._cams.append(cam)
        n = self.size
        if n > model.vis.global_.offwidth or n > model.vis.global_.offheight:
            raise InvalidInputError(f"CameraRig: {n}-px frames exceed the model's offscreen buffer "
                                    f"({model.vis.global_.offwidth} x {model.vis.global_.offheight})")
        self._rect = mujoco.MjrRect(0, 0, n, n)
        self._gl = gl_context.GLContext(n, n)
        self._gl.make_current()
        self._ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._ctx)
        self._ctx.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR  # as mujoco.Renderer sets it
        self._scene = mujoco.MjvScene(model, maxgeom=10000)
        # Planes (rbound 0) are unbounded and never culled; geoms are bounded by spheres 1% + 1 mm larger.
        self._bounded = model.geom_rbound > 0
        self._radius = model.geom_rbound * 1.01 + 1e-3
        self._znear = model.vis.map.znear * model.stat.extent
        half = np.deg2rad(model.cam_fovy[[c.fixedcamid for c in self._cams]]) / 2
        self._tan = np.tan(half)
        self._cos = np.cos(half)

    def _outside(self, data: mujoco.MjData, k: int) -> np.ndarray:
        """bool (ngeom,): geoms whose bounding sphere lies wholly outside camera ``k``'s frustum."""
        c = self._cams[k].fixedcamid
        rel = (data.geom_xpos - data.cam_xpos[c]) @ data.cam_xmat[c].reshape(3, 3)  # camera frame
        depth = -rel[:, 2]  # cameras look along their -z
        t, cos, r = self._tan[k], self._cos[k], self._radius
        side = (np.abs(rel[:, :2]) - t * depth[:, None]).max(axis=1) * cos  # distance to the nearest side plane
        return self._bounded & ((depth + r < self._znear) | (side > r))

    def render(self, data: mujoco.MjData) -> list[np.ndarray]:
        """One (size, size, 3) uint8 frame per camera, each a new array, as ``mujoco.Renderer`` returns them."""
        m, n = self.model, self.size
        self._gl.make_current()
        groups = m.geom_group.copy()
        frames = []
        try:
            for k, cam in enumerate(self._cams):
                m.geom_group[:] = np.where(self._outside(data, k), self._hidden, groups)
                mujoco.mjv_updateScene(m, data, self.option, None, cam, mujoco.mjtCatBit.mjCAT_ALL.value,
                                       self._scene)
                mujoco.mjr_render(self._rect, self._scene, self._ctx)
                pixels = np.empty((n, n, 3), np.uint8)
                mujoco.mjr_readPixels(pixels, None, self._rect, self._ctx)
                frames.append(pixels[::-1].copy())  # GL rows run bottom-up
        finally:
            m.geom_group[:] = groups
        return frames

    def close(self) -> None:
        if self._ctx is not None:
            self._gl.make_current()
            self._ctx.free()
            self._gl.free()
            self._ctx = None
