"""Videos of runs: MP4 (H.264 through the ffmpeg binary that ships inside the imageio-ffmpeg wheel),
per-frame captions (the chosen skill and its score, an intervention marker) and frame-strip PNGs.

Frames are uint8 arrays of shape (T, H, W, 3) (or (T, H, W, 1), shown as grey).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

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


class VideoWriter:
    """Stream frames into an H.264 MP4 (yuv420p, plays in browsers); use as a context manager.

    Args:
        path: output ``.mp4`` (parent folders are created).
        fps: frames per second.
        quality: 1..10 (imageio-ffmpeg's scale; 10 is x264 CRF 0).
        pad: pad odd heights/widths by one edge row/column (yuv420p needs even sizes); ``False`` makes
            odd sizes an error instead, for files whose frame size must match exactly.
    """

    def __init__(self, path: str | Path, fps: float = 10.0, quality: float = 8, pad: bool = True) -> None:
        import imageio_ffmpeg  # a core dependency, imported on first use: `import skillweave.data` stays light

        self._ffmpeg = imageio_ffmpeg
        if fps <= 0:
            raise InvalidInputError(f"fps must be positive, got {fps}")
        self.path, self.fps, self.quality, self.pad = Path(path), fps, quality, pad
        self.n_frames = 0
        self._gen: Any = None
        self._size: tuple[int, int] | None = None

    def append(self, frames: np.ndarray) -> None:
        """Add uint8 frames (T, H, W, C); every call must have the first call's frame size."""
        frames = _check_frames(frames)
        pad_h, pad_w = frames.shape[1] % 2, frames.shape[2] % 2
        if pad_h or pad_w:
            if not self.pad:
                raise InvalidInputError(f"{self.path}: H.264 needs even frame sizes, got {frames.shape[1:3]}")
            frames = np.pad(frames, ((0, 0), (0, pad_h), (0, pad_w), (0, 0)), mode="edge")
        h, w = frames.shape[1:3]
        if self._gen is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._size = (h, w)
            self._gen = self._ffmpeg.write_frames(
                str(self.path),
                (w, h),
                fps=self.fps,
                codec="libx264",
                pix_fmt_out="yuv420p",
                quality=self.quality,
                macro_block_size=1,
                ffmpeg_log_level="error",
            )
            self._gen.send(None)
        elif self._size != (h, w):
            raise InvalidInputError(f"{self.path}: frames of size {(h, w)} after frames of size {self._size}")
        for f in frames:
            self._gen.send(np.ascontiguousarray(f))
        self.n_frames += len(frames)

    def close(self) -> None:
        if self._gen is not None:
            self._gen.close()
            self._gen = None

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *_: Any) -> None:
        self.close()


def write_video(
    frames: np.ndarray,
    path: str | Path,
    fps: float = 10.0,
    captions: Sequence[str | None] | None = None,
    scale: int = 1,
) -> Path:
    """Write frames as an MP4, optionally captioned and upscaled (see :func:`caption_frames`).

    Args:
        frames: uint8 (T, H, W, C).
        path: output ``.mp4``; odd heights/widths are padded by one edge row/column.
        fps: frames per second.
        captions: optional per-frame captions.
        scale: integer upscaling of every frame.
    """
    if captions or scale > 1:
        frames = caption_frames(frames, captions or [None] * len(frames), scale)
    with VideoWriter(path, fps) as w:
        w.append(frames)
    return Path(path)


def read_video(path: str | Path) -> np.ndarray:
    """All frames of a video file as uint8 (T, H, W, 3)."""
    import imageio_ffmpeg as ffmpeg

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
