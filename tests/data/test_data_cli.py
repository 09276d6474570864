"""`skillweave data import|export|inspect` through the command line, for both formats."""

from __future__ import annotations

import json

import numpy as np
import pytest

from skillweave.cli import main
from skillweave.core.episode import Episode
from skillweave.data import load_episodes, save_episodes


def _episodes() -> list[Episode]:
    rng = np.random.default_rng(0)
    return [
        Episode(
            {
                "observation.state": rng.normal(size=(T, 4)),
                "observation.images.head": rng.integers(0, 256, (T, 6, 6, 3), dtype=np.uint8),
                "action": rng.normal(size=(T, 2)).astype(np.float32),
                "intervention": np.arange(T) % 3 == 0,
                "skill": np.arange(T) % 2,
            },
            {"seed": i, "task": "gear", "skill_names": ["planner", "dmp"]},
        )
        for i, T in enumerate((5, 8))
    ]


def _assert_same(a: list[Episode], b: list[Episode]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x.metadata == y.metadata and sorted(x.features) == sorted(y.features)
        for k in x.features:
            assert x[k].dtype == y[k].dtype
            np.testing.assert_array_equal(x[k], y[k])


@pytest.mark.parametrize(("fmt", "name"), [("lerobot", "ds_lerobot"), ("robomimic", "ds_robomimic.hdf5")])
def test_data_cli_export_import_inspect_lerobot_and_robomimic(tmp_path, capsys, fmt, name):
    eps = _episodes()
    own = save_episodes(tmp_path / "own", eps)
    out = tmp_path / name
    assert main(["data", "export", str(own), "--format", fmt, "--out", str(out)]) == 0
    assert main(["data", "import", str(out), "--out", str(tmp_path / "back")]) == 0  # format detected
    _assert_same(eps, load_episodes(tmp_path / "back"))
    capsys.readouterr()
    assert main(["data", "inspect", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert (s["format"], s["episodes"], s["frames"]) == (fmt, 2, 13)
    assert s["features"]["observation.images.head"] == {"dtype": "uint8", "frame_shape": [6, 6, 3]}
    assert s["skill_frames"] == {"planner": 7, "dmp": 6} and s["intervention_frames"] == 5
    assert main(["data", "inspect", str(own)]) == 0
    assert "skillweave" in capsys.readouterr().out


def test_data_cli_reports_bad_input_with_exit_code_2(tmp_path, capsys):
    assert main(["data", "inspect", str(tmp_path / "missing")]) == 2
    assert "does not exist" in capsys.readouterr().out
    (tmp_path / "x.txt").write_text("hi")
    assert main(["data", "inspect", str(tmp_path / "x.txt")]) == 2
    assert "cannot tell the format" in capsys.readouterr().out
    own = save_episodes(tmp_path / "own", _episodes())
    assert main(["data", "export", str(own), "--format", "lerobot", "--out", str(tmp_path / "l")]) == 0
    assert "LeRobot export" in capsys.readouterr().err  # the progress bar
    assert main(["data", "import", str(tmp_path / "l"), "--format", "lerobot", "--out", str(own)]) == 2
    assert "already holds a skillweave dataset" in capsys.readouterr().out
    # --video: cameras as MP4 video features; the 6x6 frames are even-sized RGB
    assert main(["data", "export", str(own), "--format", "lerobot", "--video", "--out", str(tmp_path / "v")]) == 0
    assert (tmp_path / "v/videos/observation.images.head/chunk-000/file-000.mp4").is_file()
    assert main(["data", "inspect", str(tmp_path / "v")]) == 0


def test_inspect_gse_reads_held_out_demos_from_lerobot_and_robomimic(tmp_path, capsys):
    import torch

    from skillweave.data import write_lerobot, write_robomimic
    from skillweave.scoring import GoalScoreEstimator, GSEConfig

    torch.set_num_threads(1)
    rng = np.random.default_rng(0)

    def demo(T: int) -> Episode:
        s = np.linspace(0, 1, T)
        x = np.stack([s, np.sin(2 * s)], 1) + rng.normal(0, 0.01, (T, 2))
        return Episode({"observation.state": x, "action": np.zeros((T, 2))})

    gse = GoalScoreEstimator(GSEConfig(feature_keys=("observation.state",), epochs=60, batch_size=32, n_mixtures=4))
    gse.fit([demo(T) for T in (30, 40, 35)])
    gse.save(tmp_path / "gse")
    held = [demo(33), demo(45)]
    for path in (write_lerobot(held, tmp_path / "held_lr"), write_robomimic(held, tmp_path / "held.hdf5")):
        out = tmp_path / f"out_{path.name}"
        capsys.readouterr()
        assert (
            main(["inspect", "gse", "--model", str(tmp_path / "gse"), "--episodes", str(path), "--out", str(out)]) == 0
        )
        metrics = json.loads((out / "gse-metrics.json").read_text())
        assert (out / "gse-traces.png").is_file()
        assert metrics["spearman_heldout"] > 0.9, metrics
