"""The command line: listing, inspecting a trace, and the reproduce entry on a tiny config."""

from __future__ import annotations

import numpy as np

from skillweave.cli import build_parser, main
from skillweave.compose import Composer, ComposerConfig
from skillweave.core import IdentityEncoder
from skillweave.experiments.registry import EXPERIMENTS, get_experiment
from skillweave.scoring.oracle import ProgressOracle
from skillweave.tasks.random_walk.env import RandomWalkEnv
from skillweave.tasks.random_walk.library import make_thesis_skills


def test_list_and_registry(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in EXPERIMENTS:
        assert name in out
    assert hasattr(get_experiment("random-walk"), "make_config")


def test_inspect_trace(tmp_path, capsys):
    trace = Composer(make_thesis_skills(19), ProgressOracle(1, 20), IdentityEncoder(),
                     ComposerConfig(n_samples=4)).run(RandomWalkEnv(19), seed=0)
    path = tmp_path / "trace.json"
    trace.to_json(path)
    assert main(["inspect", "trace", str(path), "--video", str(tmp_path / "trace.mp4")]) == 0
    assert (tmp_path / "trace.png").exists()
    assert "activations" in capsys.readouterr().out
    from skillweave.data.video import read_video

    frames = read_video(tmp_path / "trace.mp4")  # one shot per decision, the chosen skill's bar orange
    assert len(frames) == len(trace.decisions) and frames.shape[-1] == 3
    assert (np.abs(frames[0].astype(int) - [255, 127, 14]).sum(-1) < 60).any()


def test_reproduce_arguments_parse():
    args = build_parser().parse_args(["reproduce", "random-walk", "--quick", "--seeds", "3", "--backend", "ray"])
    assert args.quick and args.seeds == 3 and args.backend == "ray"
