"""Decision latency of the composer with learned models, and GSE training time on 64×64 images.

A decision = encode the observation with the VAE, roll out 5 skills' learned latent dynamics (10 steps ×
16 samples, stacked weights, one batched matmul per layer and step) and score the final states with the
GSE in one batched call. The naive baseline in the same run loops over skills, samples and steps with
one torch forward per state and scores each state alone. Also times the thesis route of decoding the
predicted latents to images and scoring them with an image GSE, and GSE training on 5 demonstrations
of 64×64 images (Adam, batch 120, up to 200 epochs, early stopping).

    .venv/bin/python benchmarks/bench_learned.py [--json FILE] [--threads 2] [--repeats 50]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from skillweave.compose import Composer, ComposerConfig
from skillweave.core.episode import Episode
from skillweave.core.results import machine_info
from skillweave.dynamics import MLPDynamics
from skillweave.dynamics.mlp import _TorchMLP
from skillweave.representation import VAE, VAEConfig, VAEStateEncoder
from skillweave.scoring import DecodedGoalScorer, GoalScoreEstimator, GSEConfig
from skillweave.skills.planner import WaypointPlannerSkill
from skillweave.tasks.stage import IMAGE_KEY, StageTaskConfig, StageTaskEnv, demonstrate

N_SKILLS, HORIZON, SAMPLES, LATENT, HIDDEN = 5, 10, 16, 8, 64


def _timeit(fn, repeats: int) -> float:
    fn()  # warm-up
    t = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t) / repeats * 1e3


def _skills(models: list[MLPDynamics]) -> list[WaypointPlannerSkill]:
    return [
        WaypointPlannerSkill(f"s{i}", 2, lambda s: np.zeros(2), 0.1, dims=[0, 1], dynamics=m)
        for i, m in enumerate(models)
    ]


def naive_decision(models: list[MLPDynamics], gse: GoalScoreEstimator, z0: np.ndarray, rng: np.random.Generator):
    """One torch forward per (skill, sample, step) and one GSE call per final state."""
    scores = []
    for m in models:
        net = _TorchMLP(m)
        mean, std, scale = (torch.from_numpy(a) for a in (m.in_mean, m.in_std, m.out_scale))
        vals = []
        for _ in range(SAMPLES):
            x = torch.from_numpy(z0.astype(np.float32))[None]
            with torch.no_grad():
                for _ in range(HORIZON):
                    h = net((x - mean) / std)
                    mu, ls = h[:, 1 : 1 + LATENT], h[:, 1 + LATENT :]
                    x = (
                        x
                        + (
                            mu
                            + ls.clamp(-7, 2).exp()
                            * torch.from_numpy(rng.standard_normal((1, LATENT), dtype=np.float32))
                        )
                        * scale
                    )
            vals.append(float(gse.score(x.double().numpy())[0]))
        scores.append(np.mean(vals))
    return int(np.argmax(scores))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", default=None, help="write the results here")
    ap.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch threads for the decision (tiny ops: extra threads only add sync cost)",
    )
    ap.add_argument("--train-threads", type=int, default=2, help="torch threads for GSE training (target: 2 cores)")
    ap.add_argument("--repeats", type=int, default=50)
    ap.add_argument("--gse-epochs", type=int, default=200)
    ap.add_argument("--skip-training", action="store_true", help="only the decision latency")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    out: dict = {
        "machine": machine_info(),
        "threads": args.threads,
        "train_threads": args.train_threads,
        "load_average": open("/proc/loadavg").read().split()[:3],
        "decision": {
            "skills": N_SKILLS,
            "horizon": HORIZON,
            "samples": SAMPLES,
            "latent_dim": LATENT,
            "hidden": HIDDEN,
        },
    }

    # models: random-init dynamics (constructor for benchmarks), a small trained latent GSE, a VAE
    env = StageTaskEnv(StageTaskConfig(image_size=32))
    demos = [demonstrate(env, rng, seed=i) for i in range(5)]
    vae = VAE(VAEConfig(latent_dim=LATENT, feature_dim=64, epochs=1, decoder="conv"))
    vae.fit(np.concatenate([d[IMAGE_KEY] for d in demos]))
    lat = [Episode({"z": vae.encode(d[IMAGE_KEY])}) for d in demos]
    gse = GoalScoreEstimator(GSEConfig(feature_keys=("z",), epochs=5))
    gse.fit(lat)
    models = [MLPDynamics(LATENT, HIDDEN, seed=i) for i in range(N_SKILLS)]
    obs, _ = env.reset(seed=0)
    composer = Composer(
        _skills(models), gse, VAEStateEncoder(vae, IMAGE_KEY), ComposerConfig(horizon=HORIZON, n_samples=SAMPLES)
    )
    z0 = vae.encode(obs[IMAGE_KEY][None])[0]
    batched = _timeit(lambda: composer.decide(obs, rng), args.repeats)
    dyn_only = _timeit(lambda: MLPDynamics.sample_many(models, z0[None], HORIZON, SAMPLES, rng), args.repeats)
    naive = _timeit(lambda: naive_decision(models, gse, z0, rng), max(3, args.repeats // 10))
    img_gse = GoalScoreEstimator(GSEConfig(feature_keys=(IMAGE_KEY,), epochs=1, feature_dim=32))
    img_gse.fit([Episode({IMAGE_KEY: d[IMAGE_KEY]}) for d in demos])
    decoded = Composer(
        _skills(models),
        DecodedGoalScorer(img_gse, vae.decode, IMAGE_KEY),
        VAEStateEncoder(vae, IMAGE_KEY),
        ComposerConfig(horizon=HORIZON, n_samples=SAMPLES),
    )
    decoded_ms = _timeit(lambda: decoded.decide(obs, rng), max(5, args.repeats // 5))
    out["decision"].update(
        {
            "batched_ms": batched,
            "dynamics_sample_many_ms": dyn_only,
            "naive_loop_ms": naive,
            "speedup_vs_naive": naive / batched,
            "decoded_image_scoring_ms": decoded_ms,
            "target_ms": 10.0,
            "meets_target": batched < 10.0,
        }
    )
    print(
        f"decision (5 skills x 10 steps x 16 samples, latent GSE): {batched:.2f} ms "
        f"(dynamics {dyn_only:.2f} ms); naive loop {naive:.1f} ms -> {naive / batched:.0f}x"
    )
    print(f"decision scoring decoded images with an image GSE: {decoded_ms:.1f} ms")

    if not args.skip_training:
        torch.set_num_threads(args.train_threads)
        env64 = StageTaskEnv(StageTaskConfig(image_size=64))
        demos64 = [Episode({IMAGE_KEY: demonstrate(env64, rng, seed=100 + i)[IMAGE_KEY]}) for i in range(5)]
        frames = sum(len(d) for d in demos64)
        cfg = GSEConfig(feature_keys=(IMAGE_KEY,), epochs=args.gse_epochs, patience=10, val_fraction=0.15)
        t0 = time.perf_counter()
        rep = GoalScoreEstimator(cfg).fit(demos64)
        secs = time.perf_counter() - t0
        per_epoch = secs / rep.epochs_run
        out["gse_training_64px"] = {
            "frames": frames,
            "epochs_run": rep.epochs_run,
            "stopped_early": rep.stopped_early,
            "best_epoch": rep.best_epoch,
            "seconds": secs,
            "seconds_per_epoch": per_epoch,
            "seconds_200_epochs_extrapolated": per_epoch * 200,
            "target_s": 120.0,
            "meets_target": secs < 120.0,
        }
        print(
            f"GSE training, 5 demos of 64x64 ({frames} frames): {secs:.1f} s for {rep.epochs_run} epochs "
            f"(early stop: {rep.stopped_early}); {per_epoch * 200:.0f} s for 200 epochs"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
