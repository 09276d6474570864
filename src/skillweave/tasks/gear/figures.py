"""Pictures of a composed gear-assembly run: Fig 20 (goal score along the run, per camera), a frame strip,
the MP4 with the running skill and its value overlaid, and one recorded composed run from a model set
(what ``skillweave demo`` shows)."""

from __future__ import annotations

import json
import textwrap
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from skillweave.tasks.gear.models import GearModels, load_models

NAME = "gear-assembly"


def fig20(rec: Mapping[str, Any], models: GearModels, out_dir: Path) -> dict[str, Any]:
    """Fig 20 and the frame strip of a recorded composed run (``composed_trial(record=True)``): writes
    ``gear-assembly_fig20.png`` and ``gear-assembly_strip.png``; returns the per-camera score traces."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    enc = models.encoder
    lat = enc.encode_frames(rec["frames_head"], rec["frames_wrist"])
    traces = {"head": models.gse_views["head"].score(lat[:, enc.head_slice()]),
              "wrist": models.gse_views["wrist"].score(lat[:, enc.wrist_slice()]),
              "both": models.gse.score(lat)}
    fig, ax = plt.subplots(figsize=(7, 3))
    for k, v in traces.items():
        ax.plot(v, label=f"{k} camera" if k != "both" else "head + wrist (composer)")
    ax.set_xlabel("control step")
    ax.set_ylabel("goal score")
    title = f"Fig 20: goal score along composed run (seed {rec['seed']}): {' → '.join(rec['sequence'])}"
    ax.set_title("\n".join(textwrap.wrap(title, 100)), fontsize=7)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out_dir / f"{NAME}_fig20.png", dpi=120)
    plt.close(fig)
    idx = np.linspace(0, len(rec["frames_head"]) - 1, 8).round().astype(int)
    strip = np.concatenate([np.concatenate([rec["frames_head"][i], rec["frames_wrist"][i]], 0) for i in idx], 1)
    Image.fromarray(strip).resize((strip.shape[1] * 2, strip.shape[0] * 2), Image.NEAREST).save(
        out_dir / f"{NAME}_strip.png")
    return {"seed": rec["seed"], "sequence": rec["sequence"], **{k: v.tolist() for k, v in traces.items()}}


def write_run_video(rec: Mapping[str, Any], path: Path) -> str:
    """MP4 of a recorded composed run (head over wrist camera, 4× upscaled) with the running skill and the
    composer's value of it overlaid on every frame; a frame strip PNG beside it. Returns the file name."""
    from skillweave.data.video import frame_strip, write_video

    frames = np.concatenate([rec["frames_head"], rec["frames_wrist"]], axis=1)
    captions: list[str | None] = [f"start: seed {rec['seed']}"]
    for d in rec["trace"]["decisions"]:
        if d.get("outcome") is None:
            continue
        score = d["scores"].get(d["chosen"])
        label = f"{d['chosen']}  value {score:.2f}" if score is not None else str(d["chosen"])
        captions += [f"{label}  ({d['outcome']['status']})"] * int(d["outcome"]["steps"])
    captions = (captions + [captions[-1]] * len(frames))[: len(frames)]
    write_video(frames, path, fps=20, captions=captions, scale=4)
    frame_strip(frames, path.with_suffix(".png"), n=8, captions=captions, scale=3)
    return path.name


def composed_demo(paths: Mapping[str, Path], out_dir: Path, seed: int = 6000, image_size: int = 64) -> dict[str, Any]:
    """One composed run (3-skill lookahead, :func:`~skillweave.tasks.gear.library.composer_config`) with the
    model set ``paths`` (e.g. :func:`~skillweave.tasks.gear.models.asset_paths`), written as MP4 + frame strip
    + trace JSON into ``out_dir``."""
    import time

    from skillweave.tasks.gear.library import composer_config, make_composer, make_library, set_threads, shared_env
    from skillweave.tasks.gear.metrics import composed_trial

    set_threads(1)
    out_dir.mkdir(parents=True, exist_ok=True)
    ccfg = composer_config()
    models = load_models(paths, ccfg.horizon)
    env = shared_env(image_size)
    composer = make_composer(make_library(models, env), models, ccfg)
    t0 = time.perf_counter()
    rec = composed_trial(composer, env, seed, record=True)
    rec["seed"] = seed
    wall = time.perf_counter() - t0
    (out_dir / f"{NAME}-trace.json").write_text(json.dumps(rec["trace"], indent=1))
    return {"success": rec["success"], "sequence": rec["sequence"],
            "video": write_run_video(rec, out_dir / f"{NAME}_composed.mp4"), "wall_s": wall}
