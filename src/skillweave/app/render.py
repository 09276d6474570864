"""Frames for the page: the task's top-down view (``tasks.navigation2d.render``) as small PNG data URLs."""

from __future__ import annotations

import base64
import io

from PIL import Image

from skillweave.tasks.navigation2d.render import MapView, render_frame

__all__ = ["MapView", "png_data_url", "render_frame"]


def png_data_url(img: Image.Image) -> str:
    """PNG as a data: URL (the page assigns it to an <img>; no binary framing needed)."""
    buf = io.BytesIO()
    img.save(buf, format="PNG", compress_level=1)  # level 1: ~3× faster than the default, frames are tiny
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")
