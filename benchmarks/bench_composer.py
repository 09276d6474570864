"""Decision latency of one Eq. 10 composer decision: vectorised vs a naive per-skill, per-sample loop.

Setting (issue 2): 5 skills x horizon 10 x 16 samples, learned MLP dynamics over a 32-d latent and an MLP
goal scorer. Three ways, measured in the same run on the same models:

- ``vectorised``: ``Composer.decide`` — all skills' dynamics stacked (``MLPDynamics.sample_many``, one
  batched matmul per layer per step) and all 5 x 16 final states scored in one call;
- ``per_skill``: ``Composer.decide`` with batching across skills switched off (one ``sample`` per skill);
- ``naive``: what one writes without thinking about batching: a Python loop over skills and samples that
  steps a torch MLP one state at a time and scores each predicted state separately.

Then the two model families behind the composer's one ``Dynamics`` contract, idle and under a background
CPU load started by this script: one busy process on every core but one (``--load-procs``), pinned to
the last cores while the deciding process is pinned to the others (``--no-pin``: both left to the
scheduler; spinners inherit this process's niceness, so under ``nice -n 19`` an unpinned spinner can share
the decision's core at equal priority and a decision waits for its slice). The question
the load answers is whether a decision's latency depends on *other* load (issue 15: torch's default threads
stall behind a busy core); a spinner on every core would also take CPU time from the decision itself, which
on a 2-core machine puts it at 1.5-2x idle whatever the code does. The composer decides with one inference
thread (``ComposerConfig.inference_threads``); torch's default thread count is measured beside it:

- ``step_ms``: step models (``MLPDynamics``, horizon 10), i.e. ``vectorised`` above;
- ``outcome_ms``: outcome models (``MLPOutcomeModel``, 3-member ensembles, one prediction of where each
  activation ends, batched across skills by ``sample_outcome_many``).

Each figure is the median wall time of ``--reps`` decisions; ``*_cpu_ms`` beside it is the median CPU time
of the deciding thread (less sensitive to other processes on a shared machine).

    python benchmarks/bench_composer.py [--json FILE] [--reps 200] [--load-procs N] [--no-pin]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from skillweave.compose import Composer, ComposerConfig
from skillweave.core import IdentityEncoder, Skill
from skillweave.core.interfaces import StateSpec
from skillweave.core.results import machine_info
from skillweave.dynamics.mlp import LOG_STD_MAX, LOG_STD_MIN, MLPDynamics, _TorchMLP
from skillweave.dynamics.outcome import MLPOutcomeModel, OutcomeConfig

N_SKILLS, HORIZON, SAMPLES, LATENT = 5, 10, 16, 32


class MLPScorer:
    """A small torch MLP goal scorer over latents: R^32 -> [0, 1]."""

    def __init__(self, latent: int, seed: int = 0) -> None:
        torch.manual_seed(seed)
        self.net = nn.Sequential(nn.Linear(latent, 64), nn.Tanh(), nn.Linear(64, 64), nn.Tanh(), nn.Linear(64, 1))
        self.net.eval()

    @torch.no_grad()
    def score(self, states: np.ndarray) -> np.ndarray:
        x = torch.from_numpy(np.asarray(states, dtype=np.float32))
        return torch.sigmoid(self.net(x))[:, 0].numpy().astype(np.float64)


class LatentSkill(Skill):
    """A skill that is only its dynamics model here: always applicable, never run."""

    def __init__(self, name: str, dynamics: MLPDynamics) -> None:
        box = gym.spaces.Box(-np.inf, np.inf, (LATENT,), np.float32)
        super().__init__(name, box, box, dynamics)

    def observe(self, s):
        return np.asarray(s, np.float32)

    def act(self, o):
        return o

    def can_start(self, s):
        return True

    def termination(self, s):
        return 1.0


class _Unbatched:
    """Hides ``sample_many`` so the composer falls back to one ``sample`` call per skill."""

    def __init__(self, m: MLPDynamics) -> None:
        self.m = m

    def sample(self, states, n_steps, n_samples, rng):
        return self.m.sample(states, n_steps, n_samples, rng)


def naive_decide(models: list[MLPDynamics], nets: list[_TorchMLP], scorer: MLPScorer, state: np.ndarray,
                 gen: torch.Generator) -> int:
    best, best_score = -1, -np.inf
    with torch.no_grad():
        for i, (m, net) in enumerate(zip(models, nets)):
            mean_in, std_in = torch.tensor(m.in_mean), torch.tensor(m.in_std)  # (copies: stacked, read-only)
            scale = torch.tensor(m.out_scale)
            total = 0.0
            for _ in range(SAMPLES):
                s = torch.from_numpy(state.astype(np.float32))[None]
                for _ in range(HORIZON):
                    h = net((s - mean_in) / std_in)
                    mu, log_std = h[:, 1 : 1 + LATENT], h[:, 1 + LATENT :]
                    eps = torch.randn(mu.shape, generator=gen)
                    s = s + (mu + torch.exp(log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)) * eps) * scale
                total += float(scorer.score(s.numpy())[0])
            if total / SAMPLES > best_score:
                best, best_score = i, total / SAMPLES
    return best


def _time(fn, reps: int) -> float:
    return _time_cpu(fn, reps)[0]


def _time_cpu(fn, reps: int) -> tuple[float, float]:
    """Median wall and thread-CPU milliseconds of one call."""
    for _ in range(max(3, reps // 20)):
        fn()
    wall, cpu = [], []
    for _ in range(reps):
        c, t = time.thread_time_ns(), time.perf_counter_ns()
        fn()
        wall.append(time.perf_counter_ns() - t)
        cpu.append(time.thread_time_ns() - c)
    return statistics.median(wall) * 1e-6, statistics.median(cpu) * 1e-6


def _spin(stop, core: int | None) -> None:
    if core is not None:
        os.sched_setaffinity(0, {core})
    x = 0
    while not stop.is_set():
        x += 1


class _Load:
    """``n`` busy processes for the duration of a ``with`` block.

    With ``pin`` (and ``os.sched_setaffinity``) the spinners are pinned to the last ``n`` cores this process
    may use and the calling (deciding) thread to the others while the block runs, so the load is *other*
    load, on cores the decision does not use, the case issue 15 asks about. Unpinned, the scheduler may put a
    spinner of the same niceness on the decision's core and a 1-3 ms decision then waits for its time slice.
    """

    def __init__(self, n: int, pin: bool = True) -> None:
        self.n = n
        cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
        self.pin = pin and 0 < n < len(cores)
        self.all_cores = set(cores)
        self.load_cores = cores[len(cores) - n :] if self.pin else []
        self.decide_cores = sorted(set(cores) - set(self.load_cores)) if self.pin else cores

    def __enter__(self) -> _Load:
        import multiprocessing as mp

        self.stop = mp.Event()
        cores = self.load_cores or [None] * self.n
        self.procs = [mp.Process(target=_spin, args=(self.stop, c), daemon=True) for c in cores]
        for p in self.procs:
            p.start()
        if self.pin:
            os.sched_setaffinity(0, self.decide_cores)
        time.sleep(0.5)
        return self

    def unpinned(self) -> contextlib.AbstractContextManager[None]:
        """Within the block this process may use every core again (the spinners stay where they are)."""
        return _affinity(self.all_cores if self.pin else None)

    def __exit__(self, *_) -> None:
        if self.pin:
            os.sched_setaffinity(0, self.all_cores)
        self.stop.set()
        for p in self.procs:
            p.join()


@contextlib.contextmanager
def _affinity(cores: set[int] | None):
    before = os.sched_getaffinity(0) if cores is not None else None
    if cores is not None:
        os.sched_setaffinity(0, cores)
    try:
        yield
    finally:
        if before is not None:
            os.sched_setaffinity(0, before)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--reps", type=int, default=200)
    ap.add_argument("--load-procs", type=int, default=max(1, (os.cpu_count() or 1) - 1),
                    help="busy processes of the background load (default: one per core but one)")
    ap.add_argument("--no-pin", action="store_true",
                    help="leave the load and the decision to the scheduler (default: load pinned to the last cores)")
    args = ap.parse_args()
    torch.set_num_threads(1)

    models = [MLPDynamics(LATENT, hidden=64, n_layers=2, seed=i) for i in range(N_SKILLS)]
    scorer = MLPScorer(LATENT)
    cfg = ComposerConfig(horizon=HORIZON, n_samples=SAMPLES)
    vec = Composer([LatentSkill(f"s{i}", m) for i, m in enumerate(models)], scorer, IdentityEncoder(), cfg)
    per = Composer([LatentSkill(f"s{i}", _Unbatched(m)) for i, m in enumerate(models)], scorer,  # type: ignore[arg-type]
                   IdentityEncoder(), cfg)
    nets = [_TorchMLP(m).eval() for m in models]
    state = np.random.default_rng(0).standard_normal(LATENT)
    rng = np.random.default_rng(1)
    gen = torch.Generator().manual_seed(1)

    vec_ms = _time(lambda: vec.decide(state, rng), args.reps)
    per_ms = _time(lambda: per.decide(state, rng), args.reps)
    naive_ms = _time(lambda: naive_decide(models, nets, scorer, state, gen), max(10, args.reps // 10))

    spec = StateSpec(LATENT)
    outcome = [MLPOutcomeModel(spec, OutcomeConfig(hidden=64, n_layers=2, ensemble=3, seed=i)) for i in range(N_SKILLS)]
    out_c = Composer([LatentSkill(f"s{i}", m) for i, m in enumerate(outcome)], scorer, IdentityEncoder(), cfg)
    default = Composer(vec.skills, scorer, IdentityEncoder(),
                       ComposerConfig(horizon=HORIZON, n_samples=SAMPLES, inference_threads=None))
    step_cpu = _time_cpu(lambda: vec.decide(state, rng), args.reps)[1]
    outcome_ms, outcome_cpu = _time_cpu(lambda: out_c.decide(state, rng), args.reps)
    load_start = os.getloadavg()[0]
    with (load := _Load(args.load_procs, pin=not args.no_pin)):
        step_loaded, step_cpu_loaded = _time_cpu(lambda: vec.decide(state, rng), args.reps)
        outcome_loaded, outcome_cpu_loaded = _time_cpu(lambda: out_c.decide(state, rng), args.reps)
        with load.unpinned():  # torch's default: one thread per core, on every core, one of them busy
            torch.set_num_threads(os.cpu_count() or 1)
            default_loaded = _time(lambda: default.decide(state, rng), args.reps)
            torch.set_num_threads(1)
    out = {
        "step_ms": vec_ms,
        "outcome_ms": outcome_ms,
        "step_ms_loaded": step_loaded,
        "outcome_ms_loaded": outcome_loaded,
        "step_ms_loaded_default_threads": default_loaded,
        "step_cpu_ms": step_cpu,
        "outcome_cpu_ms": outcome_cpu,
        "step_cpu_ms_loaded": step_cpu_loaded,
        "outcome_cpu_ms_loaded": outcome_cpu_loaded,
        "load": {"procs": args.load_procs, "cpu_count": os.cpu_count(), "load_cores": load.load_cores,
                 "decide_cores": load.decide_cores, "niceness": os.nice(0), "loadavg_1min_before": load_start,
                 "loadavg_1min_after": os.getloadavg()[0]},
        "setting": {"skills": N_SKILLS, "horizon": HORIZON, "samples": SAMPLES, "latent": LATENT},
        "vectorised_ms": vec_ms,
        "per_skill_ms": per_ms,
        "naive_ms": naive_ms,
        "ratio": naive_ms / vec_ms,
        "ratio_vs_per_skill": per_ms / vec_ms,
        "targets": {"ratio_min": 10.0, "vectorised_ms_max": 5.0, "outcome_ms_max": 1.0, "step_ms_max": 1.5},
        "machine": machine_info(),
    }
    print(f"one decision, {N_SKILLS} skills x {HORIZON} steps x {SAMPLES} samples, latent {LATENT}:")
    print(f"  vectorised (Composer.decide, stacked skills) {vec_ms:8.3f} ms")
    print(f"  per-skill  (Composer.decide, no stacking)    {per_ms:8.3f} ms   ({per_ms / vec_ms:.1f}x slower)")
    print(f"  naive loop (per skill, per sample, torch)    {naive_ms:8.3f} ms   ({naive_ms / vec_ms:.1f}x slower)")
    print(f"ratio naive/vectorised = {out['ratio']:.1f}x (target >= 10x); vectorised {vec_ms:.2f} ms (target < 5 ms)")
    print(f"outcome models {outcome_ms:.3f} ms idle, {outcome_loaded:.3f} ms loaded (target <= 1 ms); "
          f"step models {vec_ms:.3f} ms idle, {step_loaded:.3f} ms loaded (target <= 1.5 ms); "
          f"step models with torch's default threads under load {default_loaded:.3f} ms")
    print(f"CPU time of the deciding thread: outcome {outcome_cpu:.3f} / {outcome_cpu_loaded:.3f} ms, "
          f"step {step_cpu:.3f} / {step_cpu_loaded:.3f} ms (idle / loaded); load: {args.load_procs} busy "
          f"processes on {os.cpu_count()} cores, 1-min load average {load_start:.1f} before")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
