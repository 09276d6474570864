"""Videos of runs: MP4 (H.264 through the ffmpeg binary that ships inside the imageio-ffmpeg wheel),
per-frame captions (the chosen skill and its score, an intervention marker) and frame-strip PNGs.

Frames are uint8 arrays of shape (T, H, W, 3) (or (T, H, W, 1), shown as grey).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from skillweave.core.optional import require
from skillweave.core.validation import InvalidInputError


def _check_frames(frames: np.ndarray, what: str = "frames") -> np.ndarray:
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] not in (1, 3) or len(frames) == 0:
        raise InvalidInputError(f"{what} must have shape (T, H, W, 3) or (T, H, W, 1) with T > 0, got {frames.shape}")
    if frames.dtype != np.uint8:
        raise InvalidInputError(f"{what} must be uint8, got {frames.dtype}")
    return np.repeat(frames, 3, axis=-1) if frames.shape[-1] == 1 else frames


def caption_frames(
    frames: np.ndarray, captions: Sequence[str | None], scale: int = 1, color: tuple[int, int, int] = (255, 255, 255)
) -> np.ndarray:
    """Frames with one caption each, drawn on a dark band at the top (Pillow's default font).

    Args:
        frames: uint8 (T, H, W, C).
        captions: T strings (``None`` or ``""``: frame left as is); lines split on ``\\n``.
        scale: integer upscaling before drawing, so the caption stays legible on small renders.
    Returns:
        uint8 (T, H * scale, W * scale, 3).
    """
    from PIL import Image, ImageDraw, ImageFont

    frames = _check_frames(frames)
    if len(captions) != len(frames):
        raise InvalidInputError(f"got {len(captions)} captions for {len(frames)} frames")
    if scale < 1:
        raise InvalidInputError(f"scale must be >= 1, got {scale}")
    font = ImageFont.load_default()
    out = []
    for frame, text in zip(frames, captions):
        img = Image.fromarray(frame)
        if scale > 1:
            img = img.resize((img.width * scale, img.height * scale), Image.NEAREST)
        if text:
            draw = ImageDraw.Draw(img, "RGBA")
            box = draw.multiline_textbbox((3, 2), text, font=font)
            draw.rectangle((0, 0, img.width, box[3] + 3), fill=(0, 0, 0, 160))
            draw.multiline_text((3, 2), text, font=font, fill=color)
        out.append(np.asarray(img))
    return np.stack(out)


def write_video(
    frames: np.ndarray,
    path: str | Path,
    fps: float = 10.0,
    captions: Sequence[str | None] | None = None,
    scale: int = 1,
) -> Path:
    """Write an H.264 MP4 (yuv420p, plays in browsers); width and height are padded to even sizes.

    Args:
        frames: uint8 (T, H, W, C).
        path: output ``.mp4`` (parent folders are created).
        fps: frames per second.
        captions: optional per-frame captions (see :func:`caption_frames`).
        scale: integer upscaling of every frame.
    """
    ffmpeg = require("imageio_ffmpeg", "data", "MP4 videos")
    frames = (
        caption_frames(frames, captions or [None] * len(frames), scale)
        if (captions or scale > 1)
        else _check_frames(frames)
    )
    if fps <= 0:
        raise InvalidInputError(f"fps must be positive, got {fps}")
    # yuv420p needs even sizes; pad (not resize) so no pixel is resampled.
    pad_h, pad_w = frames.shape[1] % 2, frames.shape[2] % 2
    if pad_h or pad_w:
        frames = np.pad(frames, ((0, 0), (0, pad_h), (0, pad_w), (0, 0)), mode="edge")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    h, w = frames.shape[1:3]
    writer = ffmpeg.write_frames(
        str(path),
        (w, h),
        fps=fps,
        codec="libx264",
        pix_fmt_out="yuv420p",
        quality=8,
        macro_block_size=1,
        ffmpeg_log_level="error",
    )
    writer.send(None)
    for f in frames:
        writer.send(np.ascontiguousarray(f))
    writer.close()
    return path


def read_video(path: str | Path) -> np.ndarray:
    """All frames of a video file as uint8 (T, H, W, 3)."""
    ffmpeg = require("imageio_ffmpeg", "data", "MP4 videos")
    path = Path(path)
    if not path.is_file():
        raise InvalidInputError(f"video file {path} does not exist")
    gen = ffmpeg.read_frames(str(path))
    meta = next(gen)
    w, h = meta["size"]
    frames = [np.frombuffer(b, np.uint8).reshape(h, w, 3) for b in gen]
    if not frames:
        raise InvalidInputError(f"video file {path} has no frames")
    return np.stack(frames)


def frame_strip(
    frames: np.ndarray,
    path: str | Path,
    n: int = 6,
    captions: Sequence[str | None] | None = None,
    scale: int = 1,
    gap: int = 2,
) -> Path:
    """Save ``n`` evenly spaced frames side by side as one PNG (for a README or a figure)."""
    from PIL import Image

    frames = _check_frames(frames)
    if n < 1:
        raise InvalidInputError(f"a frame strip needs n >= 1, got {n}")
    idx = np.unique(np.linspace(0, len(frames) - 1, min(n, len(frames))).round().astype(int))
    picked = caption_frames(frames[idx], [captions[i] for i in idx] if captions else [None] * len(idx), scale)
    h, w = picked.shape[1:3]
    strip = np.full((h, len(idx) * (w + gap) - gap, 3), 255, np.uint8)
    for j, f in enumerate(picked):
        strip[:, j * (w + gap) : j * (w + gap) + w] = f
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(strip).save(path)
    return path
