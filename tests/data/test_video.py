"""MP4 videos with captions and frame strips, read back through ffmpeg."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from skillweave.core.validation import InvalidInputError
from skillweave.data.video import caption_frames, frame_strip, read_video, write_video


def _frames(T: int = 12, h: int = 33, w: int = 48) -> np.ndarray:
    frames = np.zeros((T, h, w, 3), np.uint8)
    for t in range(T):
        frames[t, :, : 4 * (t + 1)] = (200, 60, 30)  # a bar growing to the right
    return frames


def test_write_video_reads_back_frame_count_size_and_content(tmp_path):
    frames = _frames()
    path = write_video(frames, tmp_path / "run.mp4", fps=8)
    back = read_video(path)
    # odd heights are padded by one row for yuv420p
    assert back.shape == (12, 34, 48, 3)
    # lossy codec: compare the bar's length, not the pixels
    bar = (back[:, 10, :, 0] > 100).sum(1)
    np.testing.assert_allclose(bar, 4 * np.arange(1, 13), atol=2)


def test_captions_mark_frames_and_scale(tmp_path):
    frames = _frames(3, 20, 30)
    out = caption_frames(frames, ["mp 0.91", None, "dmp 0.42\nintervention"], scale=3)
    assert out.shape == (3, 60, 90, 3)
    plain = np.repeat(np.repeat(frames, 3, 1), 3, 2)
    np.testing.assert_array_equal(out[1], plain[1])
    assert (out[0, :12] != plain[0, :12]).any() and (out[2, 12:24] != plain[2, 12:24]).any()
    path = write_video(frames, tmp_path / "cap.mp4", fps=4, captions=["a", "b", "c"], scale=2)
    assert read_video(path).shape == (3, 40, 60, 3)
    with pytest.raises(InvalidInputError, match="2 captions for 3 frames"):
        caption_frames(frames, ["a", "b"])


def test_frame_strip_and_bad_frames(tmp_path):
    path = frame_strip(_frames(), tmp_path / "strip.png", n=4, captions=[f"t={t}" for t in range(12)])
    img = np.asarray(Image.open(path))
    assert img.shape == (33, 4 * 48 + 3 * 2, 3)
    with pytest.raises(InvalidInputError, match="must be uint8"):
        write_video(np.zeros((2, 4, 4, 3)), tmp_path / "x.mp4")
    with pytest.raises(InvalidInputError, match=r"shape \(T, H, W, 3\)"):
        write_video(np.zeros((4, 4, 3), np.uint8), tmp_path / "y.mp4")
