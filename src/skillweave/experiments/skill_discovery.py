"""Issue 21 part 3: skills from salience on the 2-D navigation task (ch. 5 feeds ch. 3).

``skillweave reproduce skill-discovery [--quick]``: for each of ``n_libraries`` design seeds, LfII (Algorithm 1,
the noisy expert, 12 demonstrations) builds nodes, salience by Q&A (option 2, the simulated expert of §5.4)
marks the salient ones, and ``skills/discovery.py`` turns the segments between salient sub-goals into DMP
skills with ball initiation sets and sub-goal terminations. Every skill's outcome model is a
``RetrievalModel`` of its own ``collect_activations`` rollouts, the GSE is learned from the same
demonstrations, and the Composer (Eq. 10) runs the discovered library and a hand-built one (go-to-target-k,
one per true sub-goal, with the same GSE and outcome-model recipe) from held-out start seeds. A second
discovered library per seed comes from option-1 salience (counterfactual avoidance, no expert answers). Writes
``skill-discovery.json`` and ``skill-discovery.png`` (salient nodes, sub-goals, segments, a composed run).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from skillweave.compose import Composer, ComposerConfig
from skillweave.core.episode import STATE, Episode
from skillweave.core.results import SeedSplit, wilson_interval, write_results
from skillweave.dynamics.collect import ExplorationSchedule, collect_activations
from skillweave.dynamics.retrieval import RetrievalModel
from skillweave.envs.navigation2d import Navigation2DEnv, NavigationTask
from skillweave.envs.recording import FrameRecorder
from skillweave.interact.demonstrators import ExpertDemonstrator
from skillweave.interact.lfii import run_lfii
from skillweave.interact.salience import RegionExpert, salience_by_avoidance, salience_by_query
from skillweave.scoring.gse import GoalScoreEstimator, GSEConfig
from skillweave.skills.discovery import DiscoveryConfig, discover_skills
from skillweave.sweep import SweepBackend
from skillweave.tasks.navigation2d import MAPS, lfii_config
from skillweave.tasks.navigation2d.avoidance import GridPolicy, NavAvoidanceSimulator
from skillweave.tasks.navigation2d.skills import NavigationEncoder, hand_built_library

NAME = "skill-discovery"


@dataclass(frozen=True)
class Config:
    """Settings (defaults: the full run).

    n_libraries: LfII runs, each giving its own demonstrations, nodes, GSE and discovered library.
    lfii_seed: the first LfII seed (design); collection seeds are 31000 + 100 i + j.
    eval_seeds / eval_offset: held-out start (reset) seeds every library is composed from.
    """

    n_libraries: int = 5
    lfii_seed: int = 30_000
    n_demos: int = 12
    qa_samples: int = 20
    discovery: DiscoveryConfig = field(default_factory=DiscoveryConfig)
    n_collect: int = 30
    collect_epsilon: float = 0.3
    gse_epochs: int = 150
    eval_seeds: int = 100
    eval_offset: int = 40_000
    n_samples: int = 5
    max_activations: int = 10
    max_steps_per_activation: int = 150
    max_step: float = 0.5
    avoidance_candidates: int = 100_000  # option-1 salience too (0: only option 2)
    clean_segments: bool = True  # DMPs fitted on segment pieces without LfII's pushed steps (D \ D_I)
    quick: bool = False

    @property
    def design_seeds(self) -> tuple[int, ...]:
        return tuple(s for v in design_seeds(self).values() for s in v)


def make_config(quick: bool = False, seeds: int | None = None) -> Config:
    cfg = replace(Config(), n_libraries=2, eval_seeds=20, n_collect=20, quick=True) if quick else Config()
    return replace(cfg, eval_seeds=seeds) if seeds is not None else cfg


def design_seeds(cfg: Config) -> dict[str, list[int]]:
    """LfII runs (each draws its demonstrations' reset seeds from its own stream) and rollout collection."""
    lib = list(range(cfg.lfii_seed, cfg.lfii_seed + cfg.n_libraries))
    return {"lfii": lib, "collection": [31_000 + 100 * i + j for i in range(cfg.n_libraries)
                                        for j in range(cfg.n_collect)]}


def evaluation_seeds(cfg: Config) -> list[int]:
    return list(range(cfg.eval_offset, cfg.eval_offset + cfg.eval_seeds))


def seed_split(cfg: Config) -> SeedSplit:
    return SeedSplit(cfg.design_seeds, tuple(evaluation_seeds(cfg)),
                     note="design: LfII run seeds (demonstrations, interventions, salience samples) and "
                     "collection reset seeds; evaluation: Navigation2D reset seeds (the start y), the same for "
                     "every library")


def fit_gse(demos: list[np.ndarray], cfg: Config, seed: int) -> GoalScoreEstimator:
    gse = GoalScoreEstimator(GSEConfig.for_vectors(vector_hidden=(64, 64), feature_dim=32, n_mixtures=5,
                                                   epochs=cfg.gse_epochs, seed=seed))
    gse.fit([Episode({STATE: d}, {}) for d in demos])
    return gse


def attach_outcome_models(skills: list[Any], seeds: list[int], cfg: Config) -> dict[str, int]:
    """Each skill's D_ω: retrieval over its own rollouts (the demonstrated order with ε-random choices)."""
    log, _ = collect_activations(
        Navigation2DEnv(NavigationTask(), max_steps=400), skills, NavigationEncoder(), seeds,
        ExplorationSchedule(epsilon=cfg.collect_epsilon, max_activations=2 * len(skills) + 2,
                            sequences=(tuple(s.name for s in skills),)),
        max_steps_per_activation=cfg.max_steps_per_activation)
    for s in skills:
        if s.name not in log:
            raise RuntimeError(f"skill {s.name} never ran in the collection; raise n_collect")
        s.dynamics = RetrievalModel(log[s.name], n_phases=1, k=5)
    return {n: len(a) for n, a in log.items()}


def _summary(lib: Any, task: NavigationTask) -> dict[str, Any]:
    dist = [float(np.min(np.linalg.norm(task.targets - g.center, axis=1))) for g in lib.subgoals]
    return {"n_skills": lib.n_skills, "n_subgoals_on_targets": int(sum(d <= task.radius for d in dist)),
            "subgoals": [{"center": g.center.tolist(), "radius": g.radius, "nodes": g.nodes, "target_distance": d,
                          "pieces": len(p)} for g, d, p in zip(lib.subgoals, dist, lib.segments)]}


def learn_library(i: int, cfg: Config) -> dict[str, Any]:
    """One design seed: LfII → salience → discovered library; GSE; outcome models for every library."""
    torch.set_num_threads(1)
    seed, task = cfg.lfii_seed + i, NavigationTask()
    lcfg = lfii_config(cfg.n_demos)
    res = run_lfii(Navigation2DEnv(task, max_steps=400), ExpertDemonstrator(task.targets, 0.1, 0.1), MAPS, lcfg,
                   np.random.default_rng(seed))
    nodes, ok = res.nodes, [d for d in res.demos if d.success]
    flags = {"query": salience_by_query(nodes.centers, nodes.radii, RegionExpert(task.targets, task.radius),
                                        cfg.qa_samples, np.random.default_rng((seed, 1)))}
    if cfg.avoidance_candidates:  # option 1 as in lfii-navigation: the gridded π under random pushes
        sim = NavAvoidanceSimulator(GridPolicy(res.policy, task, 0.1), task, lcfg.intervention, 250,
                                    int(np.median([len(d) for d in res.demos[: lcfg.n_initial]])))
        flags["avoidance"] = salience_by_avoidance(nodes.centers, nodes.radii, sim, cfg.avoidance_candidates,
                                                   np.random.default_rng((seed, 2))).salient
    libs = {k: discover_skills([MAPS.node_state(d.observations) for d in ok], nodes, f,
                               lambda o: np.asarray(o, np.float64).reshape(-1)[:2], cfg.max_step, cfg.discovery,
                               intervened=[d.intervened for d in ok] if cfg.clean_segments else None)
            for k, f in flags.items()}
    gse = fit_gse([d.observations for d in ok], cfg, seed)
    collect = design_seeds(cfg)["collection"][i * cfg.n_collect:(i + 1) * cfg.n_collect]
    hand = hand_built_library(task)
    acts = {k: attach_outcome_models(lib.skills, collect, cfg) for k, lib in libs.items()}
    acts["hand_built"] = attach_outcome_models(hand, collect, cfg)
    return {"seed": seed, "libs": libs, "lib": libs["query"], "hand": hand, "gse": gse, "nodes": nodes,
            "salient": flags["query"], "flags": flags, "demos": ok, "activations": acts, "n_demos_ok": len(ok),
            "summary": {k: _summary(lib, task) for k, lib in libs.items()}}


def compose(skills: list[Any], gse: GoalScoreEstimator, seeds: list[int], cfg: Config) -> dict[str, Any]:
    comp = Composer(skills, gse, NavigationEncoder(),
                    ComposerConfig(horizon=1, n_samples=cfg.n_samples, max_activations=cfg.max_activations,
                                   max_steps_per_activation=cfg.max_steps_per_activation, no_applicable="stop"))
    env = FrameRecorder(Navigation2DEnv(NavigationTask(), max_steps=400))
    ok, acts, visited, choice, stops, first_path, first_seq = [], [], [], [], [], None, None
    for s in seeds:
        tr = comp.run(env, seed=s)
        choice += [sum(d.applicable.values()) > 1 for d in tr.decisions]
        ok.append(bool(tr.success))
        acts.append(tr.n_activations)
        visited.append(round(tr.decisions[-1].outcome.state_after[2]) if tr.decisions and
                       tr.decisions[-1].outcome else 0)
        stops.append(tr.stop_reason if tr.success else f"{tr.stop_reason} (decision {len(tr.decisions) - 1})")
        if first_path is None:
            first_path = [np.asarray(f)[:2].tolist() for f in env.frames]  # the positions, for the figure
            first_seq = [d.chosen for d in tr.decisions]
    return {"successes": int(sum(ok)), "n": len(ok), "activations_mean": float(np.mean(acts)),
            "targets_visited_mean": float(np.mean(visited)),
            "decisions_with_choice": float(np.mean(choice)),
            "stop_reasons": {r: stops.count(r) for r in sorted(set(stops))}, "path": first_path, "sequence": first_seq}


def _rate(parts: list[dict[str, Any]]) -> dict[str, Any]:
    k, n = sum(p["successes"] for p in parts), sum(p["n"] for p in parts)
    return {"success_rate": k / n, "successes": k, "n": n, "wilson_95": list(wilson_interval(k, n)),
            "per_library": [p["successes"] / p["n"] for p in parts],
            "activations_mean": float(np.mean([p["activations_mean"] for p in parts])),
            "targets_visited_mean": float(np.mean([p["targets_visited_mean"] for p in parts])),
            "decisions_with_choice": float(np.mean([p["decisions_with_choice"] for p in parts])),
            "stop_reasons": {r: sum(p["stop_reasons"].get(r, 0) for p in parts)
                             for r in sorted({r for p in parts for r in p["stop_reasons"]})}}


def run(config: Config, out_dir: Path, backend: SweepBackend | None = None) -> dict[str, Any]:
    cfg, t0 = config, time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    split = seed_split(cfg)
    learned = [learn_library(i, cfg) for i in range(cfg.n_libraries)]
    durations = {"learn_s": time.perf_counter() - t0}
    ev = list(split.evaluation)
    runs = {k: [compose(m["libs"][k].skills, m["gse"], ev, cfg) for m in learned] for k in learned[0]["libs"]}
    hand = [compose(m["hand"], m["gse"], ev, cfg) for m in learned]
    durations["compose_s"] = time.perf_counter() - t0 - durations["learn_s"]
    h = _rate(hand)
    h["n_skills"] = NavigationTask().n_targets
    blocks = {}
    for k, parts in runs.items():
        blocks[k] = _rate(parts)
        sums = [m["summary"][k] for m in learned]
        blocks[k].update({"n_skills": float(np.mean([x["n_skills"] for x in sums])),
                          "n_skills_per_library": [x["n_skills"] for x in sums],
                          "subgoals_on_targets_per_library": [x["n_subgoals_on_targets"] for x in sums]})
    d = blocks["query"]
    results = {
        "task": "Navigation2D (thesis §5.4): visit 4 targets in order from (0, U(±π/2))",
        "discovered": {**d, "salience": "option 2: Q&A with the simulated expert of §5.4 (qa_samples per node)"},
        "hand_built": h, "true_subgoals": NavigationTask().n_targets,
        "gap_points": round(100 * (h["success_rate"] - d["success_rate"]), 2),
        "within_10_points": bool(h["success_rate"] - d["success_rate"] <= 0.10),
        "libraries": [{"seed": m["seed"], "n_demos_ok": m["n_demos_ok"], "n_nodes": len(m["nodes"]),
                       "activations": m["activations"], "hand_built_success": q["successes"] / q["n"],
                       **{k: {**m["summary"][k], "n_salient": int(m["flags"][k].sum()),
                              "success": runs[k][j]["successes"] / runs[k][j]["n"],
                              "first_sequence": runs[k][j]["sequence"]} for k in runs}}
                      for j, (m, q) in enumerate(zip(learned, hand))],
        "seeds": {**split.to_json(), "design_by_use": design_seeds(cfg)},
    }
    if "avoidance" in blocks:
        results["discovered_avoidance"] = {**blocks["avoidance"], "salience": "option 1: counterfactual avoidance"
                                           f" ({cfg.avoidance_candidates} pushed rollouts of the gridded π)"}
    n_sk = d["n_skills_per_library"]
    durations["total_s"] = time.perf_counter() - t0
    write_results(out_dir, NAME, results, config=cfg, durations=durations)
    _plot(learned[0], runs["query"][0], out_dir / f"{NAME}.png")
    print(f"{NAME}: discovered {d['success_rate']:.3f} {d['wilson_95']} ({d['n_skills']:.1f} skills, "
          f"per library {n_sk}) vs hand-built {h['success_rate']:.3f} {h['wilson_95']}; "
          f"{durations['total_s']:.0f} s")
    return results


def _plot(m: dict[str, Any], run0: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    task = NavigationTask()
    fig, axes = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True)
    nodes, lib = m["nodes"], m["lib"]
    ax = axes[0]
    for d in m["demos"]:
        ax.plot(*MAPS.node_state(d.observations).T, lw=0.5, color="0.75")
    for (cx, cy), r, s in zip(nodes.centers, nodes.radii, m["salient"]):
        ax.add_patch(Circle((cx, cy), r, fill=s, color="tab:blue", alpha=0.35 if s else 0.15, lw=0.5))
    for tx, ty in task.targets:
        ax.add_patch(Circle((tx, ty), task.radius, fill=False, color="tab:red", lw=1.5))
    ax.set_title(f"LfII seed {m['seed']}: {len(nodes)} nodes (outline), {int(m['salient'].sum())} salient (filled), "
                 "true targets (red)", fontsize=9)
    ax = axes[1]
    colors = plt.get_cmap("tab10")
    for k, (g, pieces) in enumerate(zip(lib.subgoals, lib.segments)):
        for p in pieces:
            ax.plot(p[:, 0], p[:, 1], lw=0.8, color=colors(k), alpha=0.6)
        ax.add_patch(Circle(tuple(g.center), g.radius, fill=False, color=colors(k), lw=1.5, ls="--"))
    for tx, ty in task.targets:
        ax.add_patch(Circle((tx, ty), task.radius, fill=False, color="tab:red", lw=1.0))
    p = np.array(run0["path"])
    ax.plot(p[:, 0], p[:, 1], color="k", lw=1.6, label="composed: " + " → ".join(run0["sequence"]))
    ax.plot(*p[0], "ko")
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title(f"{lib.n_skills} discovered skills (segment k coloured, dashed: the sub-goal it ends in) and a "
                 "composed run from a held-out start", fontsize=9)
    for a in axes:
        a.set_aspect("equal")
        a.set_xlim(-0.8, 4 * np.pi + 0.5)
        a.set_ylim(-2.2, 2.2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


__all__ = ["Config", "make_config", "run", "seed_split"]
