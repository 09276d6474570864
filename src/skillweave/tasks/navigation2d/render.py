"""Top-down frames of the 2-D navigation task (PIL): the app's live view and the LfII demonstration videos."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from PIL import Image, ImageDraw

from skillweave.envs.navigation2d import NavigationTask

BACKGROUND = (246, 246, 240)
CURVE = (200, 200, 200)
TARGET = (210, 60, 50)
VISITED = (60, 160, 80)
AGENT = (40, 90, 200)
PUSH = (245, 140, 20)
TRAIL = (120, 120, 160)


class MapView:
    """World (x, y) → pixel mapping of the task's workspace at a given width (height keeps the aspect)."""

    def __init__(self, task: NavigationTask, width: int = 384):
        (self.xl, self.xh), (self.yl, self.yh) = task.bounds
        self.width = int(width)
        self.scale = self.width / (self.xh - self.xl)
        self.height = round((self.yh - self.yl) * self.scale)

    def px(self, xy: np.ndarray) -> np.ndarray:
        """World points (..., 2) → pixel coordinates (..., 2), y down."""
        xy = np.asarray(xy, dtype=np.float64)
        return np.stack([(xy[..., 0] - self.xl) * self.scale, (self.yh - xy[..., 1]) * self.scale], axis=-1)


def _disc(draw: ImageDraw.ImageDraw, c: np.ndarray, r: float, **kw: object) -> None:
    draw.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], **kw)  # type: ignore[arg-type]


def _arrow(draw: ImageDraw.ImageDraw, a: np.ndarray, b: np.ndarray, color: tuple[int, int, int], w: int) -> None:
    draw.line([tuple(a), tuple(b)], fill=color, width=w)
    d = b - a
    n = float(np.hypot(*d))
    if n < 1e-6:
        return
    u, v = d / n, np.array([-d[1], d[0]]) / n
    head = min(8.0, 0.5 * n)
    draw.polygon([tuple(b), tuple(b - head * u + 0.5 * head * v), tuple(b - head * u - 0.5 * head * v)], fill=color)


def render_frame(
    task: NavigationTask,
    view: MapView,
    pos: np.ndarray,
    n_visited: int,
    trail: Sequence[np.ndarray],
    command: np.ndarray | None,
    push: np.ndarray | None,
) -> Image.Image:
    """One frame: sine guide, targets (visited green, next outlined), trail, agent, command and push arrows.

    Args:
        pos: agent location (2,). trail: past locations of this episode.
        command: the demonstrator's last step (2,) or None; push: executed − commanded step (2,) while the
            robot intervenes, else None (drawn as an orange arrow and halo so the person sees the nudge).
    """
    img = Image.new("RGB", (view.width, view.height), BACKGROUND)
    draw = ImageDraw.Draw(img)
    xs = np.linspace(view.xl, view.xh, 200)
    draw.line([tuple(p) for p in view.px(np.stack([xs, np.sin(xs)], 1))], fill=CURVE, width=1)
    r = task.radius * view.scale
    for k, t in enumerate(task.targets):
        c = view.px(t)
        _disc(draw, c, r, fill=VISITED if k < n_visited else TARGET)
        if k == n_visited:
            _disc(draw, c, r + 3, outline=(0, 0, 0), width=2)
    if len(trail) > 1:
        draw.line([tuple(p) for p in view.px(np.asarray(trail))], fill=TRAIL, width=1)
    c = view.px(pos)
    arrow_len = 6.0 * view.scale  # a 0.1 step would be 2.6 px: scale arrows so a direction is readable
    if push is not None:
        _disc(draw, c, 11, outline=PUSH, width=3)
        _arrow(draw, c, c + np.array([push[0], -push[1]]) / max(np.hypot(*push), 1e-9) * 0.25 * arrow_len, PUSH, 3)
    if command is not None and np.hypot(*command) > 1e-12:
        u = np.array([command[0], -command[1]]) / np.hypot(*command)
        _arrow(draw, c, c + 0.15 * arrow_len * u, AGENT, 2)
    _disc(draw, c, 5, fill=AGENT)
    return img
