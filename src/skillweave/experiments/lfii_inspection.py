"""Thesis ch. 5, learned space: LfII on the camera-observed Panda inspection task — Table 10, Fig 36, Fig 38.

A cell is (variant, seed): one fixed assembly (static, or parts circling on the table); per strategy,
Algorithm 1 with the noisy expert for 22 demonstrations in the latent of an ImageVAE fitted on the first 2
and fine-tuned after each further one (nodes, GP policy, GP dynamics recomputed in the new latent); then
Table 10 (rollouts of π with pushes tangential to the target) and the node Q&A (decoded samples, smallest
node first, a simulated person who sees only the images). docs/lfii-inspection.md has the choices.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from skillweave.core.results import SeedSplit, rate_with_interval, seed_ranges, write_results
from skillweave.interact.evaluation import PushConfig, perturbed_rollout
from skillweave.interact.interventions import InterventionConfig, Strategy, orthogonal_direction
from skillweave.interact.latent import LatentDynamics, LatentMapsConfig, LatentStateMaps
from skillweave.interact.lfii import LfiiConfig, run_lfii
from skillweave.interact.nodes import NodeConfig
from skillweave.interact.policy import GPPolicyConfig
from skillweave.interact.qa import ColourPartExpert, ask_smallest_first
from skillweave.representation import FitCache, ImageVAE, ImageVAEConfig
from skillweave.sweep import SweepBackend, run_cells
from skillweave.tasks import inspection as task
from skillweave.tasks.inspection import N_PARTS, PART_NAMES, PART_RGBA, InspectionConfig, figures

NAME = "lfii-inspection"
# e_r, M, the gain and the lengthscale were chosen on 0-3; the hold and the VAE's saturation weight on 0-3
# after 50000-50001 had been looked at, so those count as design seeds now; 51000-51001 were the evaluation
# seeds of a 2-seed full run, looked at before the full run went to 4 seeds; 52000-52003 the evaluation seeds
# of the 4-seed run with 3-D push directions, looked at before the pushes went to the table plane (chosen on
# 51000-51001)
DESIGN_SEEDS = seed_ranges((0, 4), (50_000, 50_002), (51_000, 51_002), (52_000, 52_004))
EVALUATION_OFFSET = 53_000
STRATEGIES = ("none", "conditional_random", "conditional_lfii")
VARIANTS = ("static", "moving")
THESIS_TABLE10 = {
    "none": [[0.151, 0.096], [0.143, 0.074], [0.237, 0.161], [0.299, 0.258]],
    "conditional_random": [[0.134, 0.114], [0.058, 0.028], [0.118, 0.103], [0.093, 0.182]],
    "conditional_lfii": [[0.158, 0.092], [0.039, 0.022], [0.065, 0.041], [0.033, 0.043]],
}


def _lfii() -> LfiiConfig:
    step = InspectionConfig().max_step
    return LfiiConfig(
        n_initial=2, n_demos=22, max_steps=InspectionConfig().max_steps,
        # pushes in the table plane (x, y), like Table 10's perturbations: LfII's "orthogonal to π" is then the
        # tangential direction, as in the thesis's 2-D task (docs/lfii-inspection.md)
        intervention=InterventionConfig(window=5, threshold=0.05, magnitude=0.03, gain=0.3, max_action_norm=step,
                                        active_dims=(0, 1)),
        # input (z / median latent distance, eef / 0.1 m, n_visited): RBF on both × δ on the parts inspected so far
        policy=GPPolicyConfig(lengthscale=1.0, signal_var=step**2, noise_var=(0.1 * step) ** 2, context_dims=1,
                              max_action_norm=step),
        nodes=NodeConfig(stride=3),
    )


@dataclass(frozen=True)
class Config:
    """Args:
    seeds: cells (assemblies and demonstration draws) per variant; seed_offset: the first evaluation seed.
    design_seeds: seeds the settings were chosen on.  strategies / variants: what is compared.
    lfii: Algorithm 1 (22 demonstrations, the first 2 plain).  vae / maps: the latent and its refits.
    rollouts: Table 10 rollouts per strategy and seed; rollout_steps: their cap.
    push_probability / push_factor: pushes start with this probability per step and are push_factor × the
        training intervention magnitude long.
    qa_samples: decoded samples per node question.  torch_threads: per cell.
    hold_steps: steps the episode goes on after the last part is inspected (the expert holds over it).
    video: film the last conditional-LfII demonstration of the first seed (MP4 + frame strip per variant).
    """

    seeds: int = 4
    seed_offset: int = EVALUATION_OFFSET
    design_seeds: tuple[int, ...] = DESIGN_SEEDS
    strategies: tuple[str, ...] = STRATEGIES
    variants: tuple[str, ...] = VARIANTS
    lfii: LfiiConfig = field(default_factory=_lfii)
    vae: ImageVAEConfig = field(default_factory=lambda: ImageVAEConfig(saturation_weight=4.0))
    maps: LatentMapsConfig = field(default_factory=lambda: LatentMapsConfig(finetune_frames=360, proprio_key="eef_pos"))
    rollouts: int = 10
    rollout_steps: int = 150
    push_probability: float = 0.1
    push_factor: float = 2.0
    qa_samples: int = 8
    expert_noise: float = 0.1
    torch_threads: int = 1
    hold_steps: int = 15
    video: bool = True


def make_config(quick: bool, seeds: int | None) -> Config:
    """Full: 4 seeds, 22 demonstrations, VAE 100 epochs. Quick: 1 seed, 10 demonstrations, 40 epochs, 6 rollouts."""
    cfg = Config()
    if quick:
        quick_lfii, quick_maps = replace(cfg.lfii, n_demos=10), replace(cfg.maps, initial_epochs=40)
        cfg = replace(cfg, seeds=1, lfii=quick_lfii, maps=quick_maps, rollouts=6)
    cfg = replace(cfg, seeds=seeds) if seeds is not None else cfg
    seed_split(cfg)
    return cfg


def seed_split(cfg: Config) -> SeedSplit:
    return SeedSplit(tuple(cfg.design_seeds), tuple(range(cfg.seed_offset, cfg.seed_offset + cfg.seeds)),
                     note="a seed s draws the assembly layout (stream [s, 1]), the demonstrations, expert noise and "
                     "interventions (stream s, the same for every strategy), the VAE weights, and the Table 10 "
                     "rollouts (stream [s, 2])")


def _tangential(obs: dict[str, np.ndarray], rng: np.random.Generator) -> np.ndarray:
    """A push direction orthogonal to the way to the next part (Table 10), in the table plane."""
    to_target = task.next_inspection_point(obs, InspectionConfig().inspect_height) - obs["eef_pos"]
    v = orthogonal_direction(to_target[:2], rng)
    return np.array([v[0], v[1], 0.0])


def _node_truth(res: Any, maps: LatentStateMaps, radius: float) -> list[int | None]:
    """Evaluation only (privileged): the part each node's member frames are at (median distance < radius)."""
    z = np.concatenate([maps.node_state(d.observations) for d in res.demos])
    eef = np.concatenate([d.observations["eef_pos"] for d in res.demos])
    parts = np.concatenate([d.observations["parts"] for d in res.demos])
    out: list[int | None] = []
    for node in res.nodes.nodes:
        idx = [int(np.argmin(((z - p) ** 2).sum(1))) for p in node.points]
        dist = np.median([task.min_part_distances(eef[[i]], parts[[i]]) for i in idx], axis=0)
        out.append(int(np.argmin(dist)) if dist.min() < radius else None)
    return out


def _table10_rollouts(env: gym.Env, res: Any, maps: LatentStateMaps, config: Config, seed: int) -> dict[str, Any]:
    """Table 10: min distance to each part over rollouts of π with tangential pushes; GP dynamics' 1-step error."""
    push = PushConfig(config.push_probability, config.push_factor * config.lfii.intervention.magnitude,
                      InspectionConfig().max_step)
    rng, dists, dyn = np.random.default_rng([seed, 2]), [], []
    for k in range(config.rollouts):
        ro = perturbed_rollout(env, lambda o: res.policy.act(maps.policy_input({n: v[None] for n, v in o.items()})[0]),
                               _tangential, push, config.rollout_steps, 10_000 * seed + k, rng)
        dists.append(task.min_part_distances(ro.observations["eef_pos"], ro.observations["parts"]))
        z, keep = maps.node_state(ro.observations), np.flatnonzero(~ro.pushed)
        pred = maps.dynamics.predict(z[keep], ro.actions[keep])  # type: ignore[union-attr]
        dyn.append([np.linalg.norm(z[keep + 1] - x, axis=1).mean() for x in (pred, z[keep])])
    return {"min_dist": np.array(dists).tolist(),
            "dynamics_one_step": dict(zip(("gp", "no_change"), np.mean(dyn, axis=0).tolist()))}


def _qa(res: Any, maps: LatentStateMaps, vae: ImageVAE, config: Config, seed: int) -> tuple[dict[str, Any], list]:
    """Node Q&A smallest-first; scored against where the nodes' frames really are (evaluation only)."""
    expert = ColourPartExpert(vae.decode, {n: 255 * PART_RGBA[i, :3] for i, n in enumerate(PART_NAMES)})
    qa = ask_smallest_first(res.nodes.centers, res.nodes.radii, expert, config.qa_samples,
                            np.random.default_rng([seed, 3]), done=expert.done)
    truth = _node_truth(res, maps, InspectionConfig().visit_radius)
    salient = [int(i) for i in np.flatnonzero(qa.salient)]
    # Fig 38 shows the first salient node of each part named (smallest first), then other salient ones
    by_part: dict[str | None, int] = {}
    for i in qa.asked:
        if qa.salient[i]:
            by_part.setdefault(expert.answers[i], i)
    firsts = list(by_part.values())
    pick = (firsts + [i for i in salient if i not in firsts])[:4] + [i for i in qa.asked if not qa.salient[i]][:4]
    images = vae.decode(res.nodes.centers[pick]) if pick else []
    shown = [(i, expert.answers.get(i), img) for i, img in zip(pick, images)]
    return {"questions": qa.n_questions, "nodes": len(res.nodes), "salient": len(salient),
            "parts_named": sorted({str(expert.answers[i]) for i in salient}),
            "parts_covered": sorted({PART_NAMES[t] for i in salient if (t := truth[i]) is not None}),
            "correct": sum(truth[i] is not None and PART_NAMES[truth[i]] == expert.answers[i] for i in salient)}, shown


def run_strategy(strategy: str, variant: str, seed: int, config: Config, cache: FitCache) -> dict[str, Any]:
    t0 = time.perf_counter()
    base = task.InspectionEnv(InspectionConfig(moving=variant == "moving"))
    layout = base.draw_layout(np.random.default_rng([seed, 1]))
    filmed = config.video and strategy == "conditional_lfii" and seed == config.seed_offset
    env = task.FilmEpisodes(task.HoldAtLastPart(task.FixedAssembly(base, layout), config.hold_steps),
                            episode=config.lfii.n_demos - 1 if filmed else None)  # the last demonstration
    vae = ImageVAE(replace(config.vae, seed=seed), fit_cache=cache)  # every strategy's first 2 demos are the same
    maps = LatentStateMaps(vae, replace(config.maps, seed=seed), dynamics=LatentDynamics())
    lcfg = replace(config.lfii, strategy=Strategy(strategy))
    expert = task.InspectionExpert(noise=config.expert_noise)
    res = run_lfii(env, expert, maps.state_maps(), lcfg, np.random.default_rng(seed))
    t_lfii = time.perf_counter() - t0
    qa, shown = _qa(res, maps, vae, config, seed)
    xy = [d.observations["eef_pos"][:, :2] for d in res.demos]
    video = {"frames": env.frames, "intervened": res.demos[-1].intervened,
             "n_visited": res.demos[-1].observations["n_visited"][:, 0]} if filmed else None
    return {
        "strategy": strategy, "variant": variant, "seed": seed, **_table10_rollouts(env, res, maps, config, seed),
        "qa": qa, "coverage_cells_1cm": len({tuple(c) for p in xy for c in np.floor(p / 0.01).astype(int)}),
        "pushed_steps": int(sum(d.intervened.sum() for d in res.demos)),
        "demos_succeeded": int(sum(d.success for d in res.demos)),
        "vae": [{k: v for k, v in vars(r).items() if k != "losses"} for r in vae.history],
        "seconds_lfii": t_lfii, "seconds": time.perf_counter() - t0,
        "figure": {"xy": [p.tolist() for p in xy], "pushed": [d.intervened.tolist() for d in res.demos],
                   "parts": res.demos[0].observations["parts"][:, :, :2].tolist(), "nodes": shown, "video": video},
    }


def run_cell(variant: str, seed: int, config: Config) -> list[dict[str, Any]]:
    torch.set_num_threads(config.torch_threads)
    cache = FitCache()
    return [run_strategy(s, variant, seed, config, cache) for s in config.strategies]


def _table(outs: list[dict[str, Any]], config: Config, variant: str) -> dict[str, Any]:
    """Per strategy and part: mean and std of the min distance over every rollout, the inspected rate (95% Wilson)."""
    table, r = {}, InspectionConfig().visit_radius
    for s in config.strategies:
        d = np.concatenate([o["min_dist"] for o in outs if o["strategy"] == s and o["variant"] == variant])
        table[s] = {f"part{k + 1}": {"mean": round(float(d[:, k].mean()), 4), "std": round(float(d[:, k].std()), 4),
                                     **rate_with_interval(int((d[:, k] < r).sum()), len(d), "inspected_rate")}
                    for k in range(N_PARTS)}
    return table


def _targets(results: dict[str, Any], config: Config) -> dict[str, bool]:
    out = {}
    for key in ("table10", "table10_moving"):
        t = results.get(key, {})
        if "conditional_lfii" in t:
            for stat in ("mean", "std"):
                lfii = t["conditional_lfii"]
                out[f"{key}_{stat}_parts2-4"] = all(lfii[f"part{k}"][stat] <= t[s][f"part{k}"][stat] + 1e-12
                                                     for s in t for k in (2, 3, 4))
    qa = results["qa"]
    out["qa_covers_every_part"] = len(qa["parts_covered"]) == N_PARTS
    out["qa_fewer_questions_than_nodes"] = qa["questions"] < qa["nodes"]
    return out


def _figures(outs: list[dict[str, Any]], config: Config, out_dir: Path) -> tuple[list[str], list[dict[str, Any]]]:
    """Fig 36, Fig 38 and, per variant, the filmed conditional-LfII demonstration (MP4 + frame strip)."""
    firsts = [o for o in outs if o["seed"] == config.seed_offset]
    paths = [str(figures.fig36(firsts, config.variants, config.strategies, out_dir / f"{NAME}_fig36.png"))]
    rows = [o for o in firsts if o["strategy"] == "conditional_lfii"] or firsts[:1]
    paths.append(str(figures.fig38(rows, out_dir / f"{NAME}_fig38.png")))
    videos = []
    for o in firsts:
        if (v := o["figure"]["video"]) is not None:
            videos.append({"variant": o["variant"], "seed": o["seed"], "demonstration": config.lfii.n_demos,
                           **figures.demo_video(v["frames"], v["intervened"], v["n_visited"],
                                                out_dir / f"{NAME}_demo_{o['variant']}.mp4",
                                                f"{o['variant']} LfII demo {config.lfii.n_demos}")})
    return paths, videos


def run(config: Config, out_dir: Path, backend: SweepBackend) -> dict[str, Any]:
    """All (variant, seed) cells → Table 10 (static, moving), Q&A, figures, ``lfii-inspection.json``."""
    t0 = time.perf_counter()
    split = seed_split(config)
    cells = [{"variant": v, "seed": s, "config": config} for s in split.evaluation for v in config.variants]
    outs = [o for c in run_cells(run_cell, cells, backend, desc=NAME) for o in c]
    t_cells = time.perf_counter() - t0
    results: dict[str, Any] = {}
    for v in config.variants:
        results["table10" if v == "static" else f"table10_{v}"] = _table(outs, config, v)
    main = [o for o in outs if o["strategy"] == "conditional_lfii" and o["variant"] == config.variants[0]] or outs[:1]
    qa = {k: int(np.mean([o["qa"][k] for o in main])) for k in ("questions", "nodes", "salient", "correct")}
    results["qa"] = {**qa, "parts_covered": sorted(set.intersection(*[set(o["qa"]["parts_covered"]) for o in main])),
                     "strategy": main[0]["strategy"], "variant": main[0]["variant"],
                     "per_run": [{k: o[k] for k in ("strategy", "variant", "seed")} | o["qa"] for o in outs]}
    # the first fit is shared by a cell's strategies (FitCache): count it once
    fits = [r for o in outs for r in (o["vae"] if o["strategy"] == config.strategies[0] else o["vae"][1:])]
    first = [o["vae"][0] for o in outs if o["strategy"] == config.strategies[0]]
    seen = sum(r["n_images"] * r["epochs"] for r in fits)
    results["vae"] = {"config": config.vae, "first_fit_s": float(np.mean([r["seconds"] for r in first])),
                      "first_fit_cpu_s": float(np.mean([r["cpu_seconds"] for r in first])),
                      "images_per_s": seen / sum(r["seconds"] for r in fits),
                      "images_per_cpu_s": seen / sum(r["cpu_seconds"] for r in fits),
                      "total_train_s": float(sum(r["seconds"] for r in fits)), "n_fits": len(fits)}
    results["thesis"] = {"table10": THESIS_TABLE10}
    results["targets_met"] = _targets(results, config)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    results["figures"], results["videos"] = _figures(outs, config, out_dir)
    results["cells"] = [{k: v for k, v in o.items() if k != "figure"} for o in outs]
    write_results(out_dir, NAME, results, config=config, seeds=split.to_json(),
                  durations={"cells_s": t_cells, "total_s": time.perf_counter() - t0})
    return results


__all__ = ["Config", "make_config", "run", "run_cell"]
