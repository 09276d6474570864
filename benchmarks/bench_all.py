"""Issue 22's speed targets, each measured against a baseline in the same run.

The baseline is the code of a git commit (default: ``git merge-base HEAD main``, the commit this branch
started from), unpacked with ``git archive`` into a temporary folder; the candidate is this working tree.
Every measurement runs in a fresh subprocess of this script (``--worker TARGET``) with ``PYTHONPATH`` on
one tree or the other, so both use the same measuring code and only the library differs. Before and after
alternate (ABBA...) over ``--reps`` repetitions and the medians are reported, so a machine whose load
drifts (a shared 2-core box) affects both sides alike.

Targets (``<target>.{before,after,ratio}`` in ``--json``; ``ratio`` is the speed-up, > 1 is faster:
before/after for times, after/before for rates):

- ``composer_overhead_us``: one ``Composer.decide`` on the 100-state random walk (5 thesis skills, horizon
  10, one sample) with trivial models: every dynamics model returns a preallocated prediction and the
  scorer reads the state, so what is timed is the composer. Beside it: ``random_walk_decide_us`` (the
  same with the real analytic random-walk models) and ``activation_step_us`` (one ``Skill.step`` +
  ``env.step`` + termination draw inside ``run_activation``).
- ``random_walk_full_s``: ``skillweave reproduce random-walk`` wall time, ``--quick`` unless ``--rw-full``
  (the ``mode`` field says which); the result JSONs of both sides are compared apart from timings and
  dates (``identical``).
- ``gse_train_s``: ``GoalScoreEstimator.fit`` on 5 synthetic demonstrations of 64x64 RGB frames
  (``--gse-frames`` each) for ``--gse-epochs`` epochs (200: the issue's setting); ``identical`` compares
  the loss curves of both sides.
- ``gear_env_steps_per_s``: ``GearAssemblyEnv`` with both 64-px cameras, ``--gear-steps`` random in-range
  actions after a reset; ``identical`` compares a hash of every observation.
- ``make_test_s`` (``--make-test``): ``pytest -q`` of each tree's own tests.
- ``specifications_full_s`` (``--specifications``): ``skillweave reproduce specifications`` (about half an
  hour per side on 2 cores).

    python benchmarks/bench_all.py --json outputs/bench/all.json [--reps 3] [--only composer_overhead_us,...]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
ALL = ("composer_overhead_us", "random_walk_full_s", "gse_train_s", "gear_env_steps_per_s", "make_test_s",
       "specifications_full_s")
HIGHER_IS_BETTER = {"gear_env_steps_per_s"}


# -- workers: run inside a subprocess with PYTHONPATH on one tree ------------------------------------------
def _median_block_us(fn, n: int, blocks: int = 7) -> float:
    per = []
    for _ in range(blocks):
        t = time.perf_counter()
        for i in range(n):
            fn(i)
        per.append((time.perf_counter() - t) / n * 1e6)
    return statistics.median(per)


def worker_composer(args: argparse.Namespace) -> dict[str, Any]:
    import numpy as np

    from skillweave.compose import Composer, ComposerConfig
    from skillweave.compose.composer import run_activation
    from skillweave.core import IdentityEncoder
    from skillweave.scoring.oracle import ProgressOracle
    try:
        from skillweave.tasks.random_walk.env import RandomWalkEnv
        from skillweave.tasks.random_walk.library import make_thesis_skills
    except ModuleNotFoundError:  # the baseline commit, before the tasks layer
        from skillweave.envs.random_walk import RandomWalkEnv
        from skillweave.skills.random_walk import make_thesis_skills

    n_states, horizon = 100, 10
    cfg = ComposerConfig(horizon=horizon, n_samples=1, max_activations=1000, max_steps_per_activation=1000)

    class TrivialDynamics:
        """A model that costs nothing: one preallocated prediction."""

        def __init__(self) -> None:
            self.out = np.full((1, 1, horizon, 1), 50.0)

        def sample(self, states, n_steps, n_samples, rng):
            return self.out

    class TrivialScorer:
        def score(self, states):
            return states[:, 0] / 101.0

    rng = np.random.default_rng(0)
    trivial = make_thesis_skills(n_states)
    for s in trivial:
        s.dynamics = TrivialDynamics()
    comp_trivial = Composer(trivial, TrivialScorer(), IdentityEncoder(), cfg)
    comp_real = Composer(make_thesis_skills(n_states, 0.2), ProgressOracle(1, n_states + 1, noise=0.2,
                                                                           rng=np.random.default_rng(1)),
                         IdentityEncoder(), cfg)
    n = args.decisions
    overhead = _median_block_us(lambda i: comp_trivial.decide(1 + i % n_states, rng), n)
    real = _median_block_us(lambda i: comp_real.decide(1 + i % n_states, rng), n)

    # Steps inside run_activation: the left skill at the wall of a long walk never ends the episode.
    env = RandomWalkEnv(n_states, max_episode_steps=10**9)
    skill = make_thesis_skills(n_states)[4]  # left_b0.5
    obs, _ = env.reset(seed=0)
    steps = 0

    def activation(_: int) -> None:
        nonlocal obs, steps
        obs, *_ = run_activation(skill, env, obs, rng, 1000)
        steps += skill.result().steps

    t = time.perf_counter()
    for i in range(n):
        activation(i)
    step_us = (time.perf_counter() - t) / max(steps, 1) * 1e6
    return {"composer_overhead_us": overhead, "random_walk_decide_us": real, "activation_step_us": step_us}


_VOLATILE = {"created", "durations", "machine"}


def worker_random_walk(args: argparse.Namespace) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="bench-rw-") as tmp:
        out = Path(tmp)
        cmd = [sys.executable, "-m", "skillweave", "reproduce", "random-walk", "--out", str(out / "rw")]
        if not args.rw_full:
            cmd.append("--quick")
        t = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=os.environ.copy())
        seconds = time.perf_counter() - t
        doc = json.loads((out / "rw" / "random-walk.json").read_text())
    result = {k: v for k, v in doc.items() if k not in _VOLATILE}
    return {"random_walk_full_s": seconds, "durations": doc.get("durations"),
            "digest": hashlib.sha256(json.dumps(result, sort_keys=True).encode()).hexdigest()}


def worker_gse(args: argparse.Namespace) -> dict[str, Any]:
    import numpy as np
    import torch

    torch.set_num_threads(args.threads)
    from skillweave.core.episode import Episode
    from skillweave.scoring.gse import GoalScoreEstimator, GSEConfig

    rng = np.random.default_rng(0)
    key = "observation.images.head"
    demos = [Episode({key: rng.integers(0, 256, (args.gse_frames, 64, 64, 3), dtype=np.uint8)})
             for _ in range(5)]
    gse = GoalScoreEstimator(GSEConfig(feature_keys=(key,), epochs=args.gse_epochs))
    t = time.perf_counter()
    report = gse.fit(demos)
    seconds = time.perf_counter() - t
    return {"gse_train_s": seconds, "images_per_s": args.gse_epochs * 5 * args.gse_frames / seconds,
            "digest": hashlib.sha256(json.dumps(report.train_loss).encode()).hexdigest()}


def worker_gear(args: argparse.Namespace) -> dict[str, Any]:
    import numpy as np

    try:
        from skillweave.tasks.gear.env import GearAssemblyConfig, GearAssemblyEnv
    except ModuleNotFoundError:  # the baseline commit, before the tasks layer
        from skillweave.envs.gear_assembly import GearAssemblyConfig, GearAssemblyEnv

    env = GearAssemblyEnv(GearAssemblyConfig(image_size=64, max_steps=10**6))
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    lo, hi = env.action_space.low.astype(np.float64), env.action_space.high.astype(np.float64)
    q0 = obs["observation.state"][:7].astype(np.float64)
    actions = [np.concatenate([np.clip(q0 + rng.normal(0, 0.05, 7), lo[:7], hi[:7]), [rng.choice([-1.0, 1.0])]])
               for _ in range(args.gear_steps)]
    h = hashlib.sha256()
    t = time.perf_counter()
    for a in actions:
        obs, *_ = env.step(a)
        for k in sorted(obs):
            h.update(np.ascontiguousarray(obs[k]).tobytes())
    seconds = time.perf_counter() - t
    env.close()
    return {"gear_env_steps_per_s": args.gear_steps / seconds, "digest": h.hexdigest(),
            "cameras": list(env.config.cameras)}


def worker_make_test(args: argparse.Namespace) -> dict[str, Any]:
    tree = Path(os.environ["PYTHONPATH"].split(os.pathsep)[0]).parent
    t = time.perf_counter()
    rc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"], cwd=tree,
                        stdout=subprocess.DEVNULL).returncode
    return {"make_test_s": time.perf_counter() - t, "returncode": rc}


def worker_specifications(args: argparse.Namespace) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="bench-spec-") as tmp:
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "skillweave", "reproduce", "specifications", "--out",
                        str(Path(tmp) / "s")], check=True, stdout=subprocess.DEVNULL)
        return {"specifications_full_s": time.perf_counter() - t}


WORKERS = {"composer_overhead_us": worker_composer, "random_walk_full_s": worker_random_walk,
           "gse_train_s": worker_gse, "gear_env_steps_per_s": worker_gear, "make_test_s": worker_make_test,
           "specifications_full_s": worker_specifications}


# -- driver -------------------------------------------------------------------------------------------------
def _git(*a: str) -> str:
    return subprocess.run(["git", *a], cwd=ROOT, check=True, capture_output=True, text=True).stdout.strip()


def baseline_tree(ref: str, dest: Path) -> str:
    commit = _git("rev-parse", ref)
    archive = subprocess.run(["git", "archive", commit], cwd=ROOT, check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return commit


def candidate_tree(dest: Path) -> None:
    """A copy of the working tree's code as it is now, so edits made while the benchmark runs do not leak
    into later repetitions."""
    for name in ("src", "tests", "benchmarks"):
        shutil.copytree(ROOT / name, dest / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for name in ("pyproject.toml", "Makefile"):
        shutil.copy2(ROOT / name, dest / name)


def run_worker(target: str, tree: Path, args: argparse.Namespace, worker: Path) -> dict[str, Any]:
    env = os.environ.copy()
    env.update(PYTHONPATH=str(tree / "src"), OMP_NUM_THREADS="1", MUJOCO_GL=env.get("MUJOCO_GL", "egl"))
    cmd = [sys.executable, str(worker), "--worker", target,
           "--decisions", str(args.decisions), "--gse-epochs", str(args.gse_epochs),
           "--gse-frames", str(args.gse_frames), "--gear-steps", str(args.gear_steps),
           "--threads", str(args.threads)] + (["--rw-full"] if args.rw_full else [])
    p = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{target} on {tree} failed:\n{p.stderr[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--baseline", default=None, help="git ref of the baseline (default: merge-base HEAD main)")
    ap.add_argument("--reps", type=int, default=3, help="alternating before/after repetitions per target")
    ap.add_argument("--only", default=None, help="comma-separated targets (default: all not skipped)")
    ap.add_argument("--rw-full", action="store_true", help="time the full random walk, not --quick")
    ap.add_argument("--rw-reps", type=int, default=1, help="repetitions of the random-walk run")
    ap.add_argument("--make-test", action="store_true", help="also time pytest of both trees (long)")
    ap.add_argument("--specifications", action="store_true", help="also time the specifications run (long)")
    ap.add_argument("--decisions", type=int, default=2000)
    ap.add_argument("--gse-epochs", type=int, default=200)
    ap.add_argument("--gse-frames", type=int, default=100, help="frames per GSE demonstration")
    ap.add_argument("--gse-reps", type=int, default=1)
    ap.add_argument("--gear-steps", type=int, default=200)
    ap.add_argument("--threads", type=int, default=1, help="torch threads in the GSE worker")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()

    if args.worker:
        print(json.dumps(WORKERS[args.worker](args)))
        return 0

    targets = args.only.split(",") if args.only else [
        t for t in ALL
        if (t != "make_test_s" or args.make_test) and (t != "specifications_full_s" or args.specifications)]
    unknown = set(targets) - set(ALL)
    if unknown:
        ap.error(f"unknown targets {sorted(unknown)}; choose from {ALL}")
    ref = args.baseline or _git("merge-base", "HEAD", "main")
    reps = {"random_walk_full_s": args.rw_reps, "gse_train_s": args.gse_reps, "make_test_s": 1,
            "specifications_full_s": 1}
    doc: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="bench-all-") as tmp:
        base, cand = Path(tmp) / "before", Path(tmp) / "after"
        base.mkdir()
        cand.mkdir()
        commit = baseline_tree(ref, base)
        candidate_tree(cand)
        worker = Path(tmp) / "bench_all_worker.py"  # the measuring code, fixed for the whole run
        shutil.copy2(Path(__file__).resolve(), worker)
        doc["meta"] = {"baseline": commit, "candidate": _git("rev-parse", "HEAD"),
                       "candidate_dirty": bool(_git("status", "--porcelain")),
                       "machine": platform.platform(), "cpus": os.cpu_count(),
                       "loadavg_start": os.getloadavg(), "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        for target in targets:
            runs: dict[str, list[dict[str, Any]]] = {"before": [], "after": []}
            n = reps.get(target, args.reps)
            for r in range(n):
                order = [("before", base), ("after", cand)] if r % 2 == 0 else [("after", cand), ("before", base)]
                for side, tree in order:
                    runs[side].append(run_worker(target, tree, args, worker))
                    print(f"  {target} {side} rep {r + 1}/{n}: {runs[side][-1].get(target):.4g}", flush=True)
            entry: dict[str, Any] = {}
            for key in runs["before"][0]:
                vals = [x[key] for x in runs["before"]], [x[key] for x in runs["after"]]
                if isinstance(vals[0][0], (int, float)) and not isinstance(vals[0][0], bool):
                    b, a = statistics.median(vals[0]), statistics.median(vals[1])
                    better = a / b if key in HIGHER_IS_BETTER or key.endswith("_per_s") else b / a
                    name = "" if key == target else key + "."
                    entry.update({f"{name}before": b, f"{name}after": a, f"{name}ratio": better})
                    entry.setdefault("runs", {})[key] = {"before": vals[0], "after": vals[1]}
                elif key == "digest":
                    entry["identical"] = len(set(vals[0]) | set(vals[1])) == 1
                else:
                    entry.setdefault("detail", {})[key] = {"before": vals[0], "after": vals[1]}
            entry["reps"] = n
            if target == "random_walk_full_s":
                entry["mode"] = "full" if args.rw_full else "quick"
            if target == "gse_train_s":
                entry["setting"] = f"{args.gse_epochs} epochs, 5 demos x {args.gse_frames} frames, 64x64, " \
                                   f"{args.threads} torch thread(s)"
            doc[target] = entry
            print(f"{target}: before {entry['before']:.4g}  after {entry['after']:.4g}  "
                  f"speed-up x{entry['ratio']:.2f}" + (f"  identical={entry['identical']}" if "identical" in entry
                                                       else ""), flush=True)
        doc["meta"]["loadavg_end"] = os.getloadavg()
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
