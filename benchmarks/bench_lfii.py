"""LfII speed: per-step intervention decision, GP refit, minimum enclosing ball in 512-d.

Every figure is a ratio against a baseline measured in the same run:
- decision: π(o) + trigger/attractor per teleoperation step (20 Hz budget 50 ms; target < 1 ms), numpy
  backend vs scikit-learn and GPyTorch backends;
- refit after a demonstration at 2k points (target < 100 ms): incremental block-Cholesky vs full refits;
- minimum enclosing ball of 1000 points in 512-d: Frank–Wolfe + polish vs ``miniball``, ``cyminiball``
  (each in a subprocess with a time limit, since they stall on full-rank data) and a generic QP (OSQP).

    .venv/bin/python benchmarks/bench_lfii.py [--json FILE] [--quick]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from skillweave.interact.interventions import InterventionConfig, InterventionController, Strategy
from skillweave.interact.miniball import frank_wolfe_ball
from skillweave.interact.policy import GPPolicy, GPPolicyConfig


def _timeit(fn, repeats: int) -> dict[str, float]:
    """Wall-clock median/p99 and thread-CPU p99 (on shared cores the wall tail is mostly preemption)."""
    ts, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.thread_time()
        fn()
        ts.append(time.perf_counter() - t)
        cpu.append(time.thread_time() - c)
    a = np.array(ts)
    return {
        "median_ms": float(np.median(a) * 1e3),
        "p99_ms": float(np.percentile(a, 99) * 1e3),
        "cpu_p99_ms": float(np.percentile(cpu, 99) * 1e3),
        "n": repeats,
    }


def _nav_like_data(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Policy inputs like the 2-D task's: (x, y, n_visited) along four segments, steps of length 0.1."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 4 * np.pi, n)
    y = np.sin(x) + 0.3 * rng.normal(size=n)
    phase = np.floor((x - np.pi / 4) / np.pi).clip(0, 3) + 1
    ang = rng.uniform(-0.6, 0.6, n)
    return np.column_stack([x, y, phase]), 0.1 * np.column_stack([np.cos(ang), np.sin(ang)])


def bench_decision(quick: bool) -> dict[str, Any]:
    x, y = _nav_like_data(1500)
    out: dict[str, Any] = {"train_points": 1500}
    queries = x[np.random.default_rng(1).integers(0, len(x), 2000)]
    for backend in ("numpy", "sklearn", "gpytorch"):
        pol = GPPolicy(GPPolicyConfig(backend=backend, context_dims=1)).fit(x, y)
        ctl = InterventionController(Strategy.CONDITIONAL_LFII, InterventionConfig(), np.random.default_rng(0))
        it = iter(np.tile(queries, (4, 1)))
        demo = np.array([0.1, 0.0])

        def step(pol: GPPolicy = pol, ctl: InterventionController = ctl, it=it, demo=demo) -> None:
            ctl.step(pol.act(next(it)), demo)

        reps = 200 if backend == "gpytorch" or quick else 2000
        step()
        out[backend] = _timeit(step, reps)
    base = out["numpy"]["median_ms"]
    out["speedup_vs_sklearn"] = out["sklearn"]["median_ms"] / base
    out["speedup_vs_gpytorch"] = out["gpytorch"]["median_ms"] / base
    out["target_ms"] = 1.0
    out["meets_target"] = out["numpy"]["median_ms"] < 1.0  # p99 is reported too: shared cores add jitter
    return out


def bench_refit(quick: bool) -> dict[str, Any]:
    """Refit after appending one demonstration (150 points) to 1850: the configuration the experiment uses
    (RBF × δ(phase) context kernel, incremental) against full refits and a single joint GP."""
    x, y = _nav_like_data(2000, seed=2)
    joint = x * [1.0, 1.0, 10.0]  # the phase as a far-apart continuous input: one 2000-point GP
    n_old = 1850
    reps = 3 if quick else 7
    out: dict[str, Any] = {"points": 2000, "appended": 2000 - n_old}
    ctx = GPPolicyConfig(context_dims=1)

    def incremental(cfg: GPPolicyConfig, data: np.ndarray) -> dict[str, float]:
        ts = []
        for _ in range(reps):
            pol = GPPolicy(cfg).fit(data[:n_old], y[:n_old])
            t = time.perf_counter()
            pol.fit(data, y)
            ts.append(time.perf_counter() - t)
            assert all(m.appended for m in pol._models.values())  # type: ignore[attr-defined]
        return {"median_ms": float(np.median(ts) * 1e3), "n": reps}

    out["ours_context_incremental"] = incremental(ctx, x)
    out["joint_incremental"] = incremental(GPPolicyConfig(), joint)
    out["context_full"] = _timeit(lambda: GPPolicy(ctx).fit(x, y), reps)
    out["joint_full"] = _timeit(lambda: GPPolicy().fit(joint, y), reps)
    sk_ctx = GPPolicyConfig(backend="sklearn", context_dims=1)
    out["sklearn_context_full"] = _timeit(lambda: GPPolicy(sk_ctx).fit(x, y), reps)
    out["sklearn_joint_full"] = _timeit(lambda: GPPolicy(GPPolicyConfig(backend="sklearn")).fit(joint, y), reps)
    out["gpytorch_context_full"] = _timeit(
        lambda: GPPolicy(GPPolicyConfig(backend="gpytorch", context_dims=1)).fit(x, y), max(2, reps // 2)
    )
    base = out["ours_context_incremental"]["median_ms"]
    for k in list(out):
        if isinstance(out[k], dict) and k != "ours_context_incremental":
            out[f"speedup_vs_{k}"] = out[k]["median_ms"] / base
    out["target_ms"] = 100.0
    out["meets_target"] = base < 100.0
    return out


def _meb_worker(name: str, points: np.ndarray, queue: mp.Queue) -> None:
    t = time.perf_counter()
    if name == "miniball":
        import miniball

        _, r2 = miniball.get_bounding_ball(points)
    else:
        import cyminiball

        _c, r2 = cyminiball.compute(points)
    queue.put((time.perf_counter() - t, float(np.sqrt(r2))))


def _meb_reference(name: str, points: np.ndarray, limit_s: float) -> dict[str, Any]:
    import importlib.util

    if importlib.util.find_spec(name) is None:
        return {"finished": False, "error": f"{name} is not installed"}
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    proc = ctx.Process(target=_meb_worker, args=(name, points, q))
    proc.start()
    proc.join(limit_s)
    if proc.is_alive():
        proc.terminate()
        proc.join()
        return {"finished": False, "limit_s": limit_s}
    if q.empty():
        return {"finished": False, "error": f"exit code {proc.exitcode}"}
    sec, r = q.get()
    return {"finished": True, "ms": sec * 1e3, "radius": r}


def _meb_qp(points: np.ndarray) -> tuple[float, float]:
    """Dual QP min λᵀGλ − ‖p‖²ᵀλ on the simplex with OSQP via qpsolvers."""
    import scipy.sparse as sp
    from qpsolvers import solve_qp

    q0 = points - points.mean(0)
    g = q0 @ q0.T
    n = len(points)
    t = time.perf_counter()
    lam = solve_qp(
        sp.csc_matrix(2 * g),
        -np.diag(g),
        G=None,
        h=None,
        A=sp.csc_matrix(np.ones((1, n))),
        b=np.ones(1),
        lb=np.zeros(n),
        ub=np.ones(n),
        solver="osqp",
        eps_abs=1e-9,
        eps_rel=1e-9,
        max_iter=100_000,
    )
    sec = time.perf_counter() - t
    c = lam @ q0
    return sec, float(np.max(np.linalg.norm(q0 - c, axis=1)))


def bench_meb(quick: bool) -> dict[str, Any]:
    p = np.random.default_rng(0).normal(size=(1000, 512))
    limit = 10.0 if quick else 60.0
    out: dict[str, Any] = {"points": 1000, "dims": 512}
    t = time.perf_counter()
    ball = frank_wolfe_ball(p)
    out["ours"] = {"ms": (time.perf_counter() - t) * 1e3, "radius": ball.radius, "exact": ball.exact}
    sec, r = _meb_qp(p)
    out["qp_osqp"] = {"ms": sec * 1e3, "radius": r}
    out["speedup_vs_qp_osqp"] = out["qp_osqp"]["ms"] / out["ours"]["ms"]
    out["radius_gap_vs_qp"] = (r - ball.radius) / ball.radius  # > 0: the QP's ball is larger (less accurate)
    for name in ("miniball", "cyminiball"):
        ref = _meb_reference(name, p, limit)
        out[name] = ref
        if ref.get("finished"):
            out[f"speedup_vs_{name}"] = ref["ms"] / out["ours"]["ms"]
            out[f"radius_gap_vs_{name}"] = (ref["radius"] - ball.radius) / ball.radius
        elif "error" in ref:
            out[f"speedup_vs_{name}"] = f"unavailable ({ref['error']})"
        else:
            out[f"speedup_vs_{name}"] = f"> {limit * 1e3 / out['ours']['ms']:.0f} (did not finish in {limit:.0f} s)"
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--quick", action="store_true", help="fewer repeats, shorter time limits")
    args = ap.parse_args()
    results = {
        "decision": bench_decision(args.quick),
        "refit": bench_refit(args.quick),
        "meb_512d": bench_meb(args.quick),
    }
    d, r, m = results["decision"], results["refit"], results["meb_512d"]
    print(
        f"decision/step  numpy {d['numpy']['median_ms']:.3f} ms (wall p99 {d['numpy']['p99_ms']:.3f}, "
        f"cpu p99 {d['numpy']['cpu_p99_ms']:.3f}) | "
        f"x{d['speedup_vs_sklearn']:.1f} vs sklearn, x{d['speedup_vs_gpytorch']:.1f} vs gpytorch | "
        f"target < 1 ms: {d['meets_target']}"
    )
    print(
        f"refit 2k       ours {r['ours_context_incremental']['median_ms']:.1f} ms | "
        f"x{r['speedup_vs_joint_incremental']:.1f} vs joint-GP incremental "
        f"({r['joint_incremental']['median_ms']:.0f} ms), x{r['speedup_vs_context_full']:.1f} vs full refit, "
        f"x{r['speedup_vs_sklearn_context_full']:.1f} vs sklearn, x{r['speedup_vs_sklearn_joint_full']:.1f} vs "
        f"sklearn joint, x{r['speedup_vs_gpytorch_context_full']:.1f} vs gpytorch | "
        f"target < 100 ms: {r['meets_target']}"
    )
    print(
        f"MEB 1000x512   ours {m['ours']['ms']:.1f} ms (exact={m['ours']['exact']}) | "
        f"x{m['speedup_vs_qp_osqp']:.1f} vs OSQP (radius gap {m['radius_gap_vs_qp']:.2e}) | "
        f"miniball: {m['speedup_vs_miniball']} | cyminiball: {m['speedup_vs_cyminiball']}"
    )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
