import json

import numpy as np
import pytest

from skillweave.core.episode import Episode
from skillweave.core.validation import InvalidInputError
from skillweave.data import DatasetReport, EpisodeRecorder, load_episodes, save_episodes


def _frame(t: int) -> dict[str, np.ndarray]:
    return {
        "observation.state": np.full(3, float(t)),
        "observation.images.top": np.full((8, 8, 3), t, np.uint8),
        "action": np.zeros(2, np.float32),
    }


def test_record_and_reload(tmp_path):
    rec = EpisodeRecorder(tmp_path)
    for ep in range(2):
        rec.start({"seed": ep})
        for t in range(5 + ep):
            rec.add(_frame(t))
        rec.finish(success=True)
    eps = load_episodes(tmp_path, keys=["observation.state", "observation.images.top"])
    assert [len(e) for e in eps] == [5, 6]
    assert eps[1].metadata == {"seed": 1, "success": True}
    np.testing.assert_array_equal(eps[0]["observation.images.top"][3], np.full((8, 8, 3), 3, np.uint8))
    # a new recorder appends after the existing episodes
    save_episodes(tmp_path, [eps[0]])
    assert len(load_episodes(tmp_path)) == 3


def test_crash_mid_episode_keeps_earlier_episodes(tmp_path):
    rec = EpisodeRecorder(tmp_path)
    with rec.episode({"seed": 0}) as r:
        for t in range(4):
            r.add(_frame(t))
    with pytest.raises(RuntimeError), rec.episode({"seed": 1}) as r:
        r.add(_frame(0))
        raise RuntimeError("simulated crash")
    # simulate a crash between the durable file and its index line, plus a torn index line
    ep = Episode({k: np.stack([_frame(t)[k] for t in range(3)]) for k in _frame(0)})
    rec.write(ep)
    lines = (tmp_path / "index.jsonl").read_text().splitlines()
    (tmp_path / "index.jsonl").write_text(lines[0] + "\n" + lines[1][:10])
    (tmp_path / "episode_000099.safetensors.tmp").write_bytes(b"partial")
    report = DatasetReport()
    eps = load_episodes(tmp_path, report=report)
    assert len(eps) == 1 and report.n_episodes == 1
    assert any("torn" in s for s in report.skipped) and any("not in the index" in s for s in report.skipped)
    EpisodeRecorder(tmp_path)  # reopening cleans leftover temp files
    assert not list(tmp_path.glob("*.tmp"))


def test_loader_errors_name_the_problem(tmp_path):
    with pytest.raises(InvalidInputError, match="does not exist"):
        load_episodes(tmp_path / "nope")
    rec = EpisodeRecorder(tmp_path)
    with pytest.raises(InvalidInputError, match="no frames"):
        rec.start()
        rec.finish()
    rec.start()
    rec.add(_frame(0))
    rec.add({"observation.state": np.zeros(3)})
    with pytest.raises(InvalidInputError, match="keys"):
        rec.finish()
    rec.write(Episode({"observation.state": np.zeros((3, 2))}))
    (tmp_path / "index.jsonl").write_text(json.dumps({"file": "episode_000123.safetensors", "length": 3}) + "\n")
    with pytest.raises(InvalidInputError, match="missing"):
        load_episodes(tmp_path)
    (tmp_path / "empty").mkdir()
    with pytest.raises(InvalidInputError, match="empty"):
        load_episodes(tmp_path / "empty", keys=["observation.state"])
