"""``skillweave demo``: the embedded default job — a short tour of composition, under two minutes.

1. The random walk with the thesis's five controllers and noisy oracle models (Fig 16 trace, a small
   Fig 17 heatmap, baselines).
2. The learned-models testbed: a Goal Score Estimator (MDN) and latent dynamics learned from a few
   demonstrations compose a planner, a DMP and an image policy (when that part is installed).
3. The robot: the simulated Panda composes the gear assembly (MP, DMP and CNN skills, a 3-skill lookahead)
   with the models shipped in the package (trained by ``skillweave reproduce gear-assembly``), written as
   an MP4 with the running skill and its value overlaid, a frame strip and the trace (open it in
   ``skillweave serve``).
"""

from __future__ import annotations

import importlib
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from skillweave.experiments import random_walk
from skillweave.sweep import SweepBackend


def main(out_dir: Path, backend: SweepBackend, console: Console | None = None) -> int:
    console = console or Console()
    out_dir = Path(out_dir)
    t0 = time.perf_counter()
    console.rule("[bold]skillweave demo[/bold]: composing diverse skills (thesis ch. 3)")
    cfg = replace(random_walk.make_config(quick=True, seeds=20),
                  grid=tuple(np.round(np.linspace(0.0, 0.5, 4), 3)), smdp_train_episodes=1000)
    rw = random_walk.run(cfg, out_dir / "random-walk", backend)

    table = Table(title="demo results")
    table.add_column("part")
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_row("random walk", "19 states, p=q=0.2: median activations", f"{rw['walk19']['median_activations']:.1f}")
    table.add_row("random walk", "100 states noise-free: mean activations", f"{rw['walk100']['mean_activations']:.1f}")
    table.add_row("random walk", "uniform-random selection: mean activations",
                  f"{rw['baselines']['uniform_random']['mean_activations']:.1f}")
    table.add_row("random walk", "SMDP-Q episodes to match the composer", str(rw["smdp_q"]["episodes_to_match"]))

    try:
        learned = importlib.import_module("skillweave.experiments.learned_composition")
    except ModuleNotFoundError:
        learned = None
    if learned is not None and hasattr(learned, "demo_section"):
        console.rule("learned Goal Score Estimator + latent dynamics")
        lc = learned.demo_section(out_dir / "learned-composition")
        for k, v in _flatten(lc).items():
            if isinstance(v, int | float) and not isinstance(v, bool):
                table.add_row("learned composition", k, f"{v:.3g}")
    from skillweave.tasks.gear.models import ASSETS

    if ASSETS.is_dir():
        from skillweave.tasks.gear.figures import composed_demo
        from skillweave.tasks.gear.models import asset_paths

        console.rule("the robot: a composed gear assembly on a simulated Panda")
        g = composed_demo(asset_paths(ASSETS), out_dir / "gear-assembly")
        table.add_row("gear assembly", "composed run (seed 6000)", f"{'success' if g['success'] else 'failed'}: "
                      f"{' → '.join(g['sequence'])}")
        table.add_row("gear assembly", "video", str(out_dir / "gear-assembly" / g["video"]))
    console.print(table)
    console.print(f"plots and JSON in [bold]{out_dir}[/bold]; took {time.perf_counter() - t0:.0f}s")
    return 0


def _flatten(d: dict, prefix: str = "") -> dict:
    out: dict = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out
