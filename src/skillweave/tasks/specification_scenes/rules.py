"""Table 5 / Fig 31 on the drill workbench: CP-SAT rule envelopes from the participants' demonstrations,
a cost map from the fitted rules and a path planned on it."""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np


def rules_section(examples: Sequence[int], out_dir: Path, rng: np.random.Generator) -> dict:
    """Table 5 / Fig 31: CP-SAT envelopes on the drill workbench per participant as the valid (invalid)
    examples grow through ``examples``, a cost map from participant 1's safest rules and a planned path;
    ``fig31_envelopes.png``, ``fig31_costmap_path.png``."""
    import matplotlib.pyplot as plt

    from skillweave.specify.rules import RuleFitter, cost_map, distances, is_valid, plan_path
    from skillweave.specify.workbench import AREA, DRILL_GOAL, DRILL_START, OBJECTS, PARTICIPANTS, demonstrations

    n_max = max(examples)
    res: dict = {}
    times: list[float] = []
    fig, axes = plt.subplots(2, len(PARTICIPANTS), figsize=(4.5 * len(PARTICIPANTS), 7), squeeze=False)
    fitted = {}
    for c, p in enumerate(PARTICIPANTS):
        trs, v = demonstrations(p, n_max, n_max, rng)
        d = distances(trs, OBJECTS)
        iv, ii = np.flatnonzero(v), np.flatnonzero(~v)
        prog: dict = {"vary_valid": [], "vary_invalid": []}
        cache: dict = {}
        for key, counts in (("vary_valid", [(k, n_max) for k in examples]),
                            ("vary_invalid", [(n_max, k) for k in examples])):
            for nv, ni in counts:
                if (nv, ni) not in cache:  # the two sweeps share their last point
                    idx = np.concatenate([iv[:nv], ii[:ni]])
                    cache[nv, ni] = RuleFitter([d[i] for i in idx], v[idx], p.f_max).envelope()
                    times += cache[nv, ni].solve_times_s
                env = cache[nv, ni]
                prog[key].append({"n_valid": int(nv), "n_invalid": int(ni), "bounds": env.bounds,
                                  "lt_min": env.lt_min, "lt_max": env.lt_max})
        final = prog["vary_valid"][-1]
        truth = p.truth()
        res[p.name] = {
            name: {"min": final["bounds"][name][0], "max": final["bounds"][name][1], "true": truth[name],
                   "lt_min": final["lt_min"][name], "lt_max": final["lt_max"][name],
                   "inside": final["bounds"][name][0] <= truth[name] <= final["bounds"][name][1]}
            for name in truth
        }
        res[p.name]["f_max"] = p.f_max
        res[p.name]["progression"] = prog
        widths = [sum(b["bounds"][n][1] - b["bounds"][n][0] for n in truth) for b in prog["vary_valid"]]
        widths_i = [sum(b["bounds"][n][1] - b["bounds"][n][0] for n in truth) for b in prog["vary_invalid"]]
        res[p.name]["narrows"] = bool(widths[-1] <= widths[0] and widths_i[-1] <= widths_i[0]
                                      and widths[-1] < widths[0] + widths_i[0])
        fitted[p.name] = final
        for r, key in enumerate(("vary_valid", "vary_invalid")):
            ax = axes[r, c]
            xs = [b["n_valid" if key == "vary_valid" else "n_invalid"] for b in prog[key]]
            for name, col in zip(truth, ("k", "tab:blue", "tab:orange")):
                lo = [b["bounds"][name][0] for b in prog[key]]
                hi = [b["bounds"][name][1] for b in prog[key]]
                ax.fill_between(xs, lo, hi, color=col, alpha=0.25)
                ax.axhline(truth[name], color=col, ls="--", lw=0.8)
                ax.plot(xs, hi, color=col, label=name)
                ax.plot(xs, lo, color=col)
            ax.set_xscale("log")
            ax.set_xticks(xs, [str(x) for x in xs])
            ax.minorticks_off()
            ax.set_xlabel("valid examples" if key == "vary_valid" else "invalid examples")
            ax.set_ylabel("threshold (px)")
            ax.set_title(f"{p.name}: envelope ({n_max} {'invalid' if key == 'vary_valid' else 'valid'} fixed)")
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out_dir / "fig31_envelopes.png", dpi=110)
    plt.close(fig)

    # cost map from participant 1's safest fitted rules, and one planned path
    p = PARTICIPANTS[0]
    b = fitted[p.name]["bounds"]
    t_min, radii = b["T_min"][1], np.array([b["R_1"][1], b["R_2"][1]])
    cmap = cost_map((AREA[1], AREA[0]), OBJECTS, t_min, radii)
    t0 = time.perf_counter()
    path = plan_path(cmap, tuple(DRILL_START.astype(int)), tuple(DRILL_GOAL.astype(int)), weight=1.0)
    plan_s = time.perf_counter() - t0
    # resample at the demonstrations' typical spacing before judging it with the true rule
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0], np.cumsum(seg)])
    q = np.linspace(0, s[-1], max(3, int(s[-1] / 5)))
    judged = np.stack([np.interp(q, s, path[:, 0]), np.interp(q, s, path[:, 1])], -1)
    dj = distances([judged], OBJECTS)[0]
    plan = {"participant": p.name, "thresholds_used": {"T_min": t_min, "R": radii.tolist()},
            "length_px": float(s[-1]), "straight_px": float(np.linalg.norm(DRILL_GOAL - DRILL_START)),
            "valid_under_true_rule": {q_.name: is_valid(dj, q_.t_min, q_.radii, q_.f_max) for q_ in PARTICIPANTS},
            "plan_seconds": plan_s}
    fig, ax = plt.subplots(figsize=(6, 4.5))
    shown = np.where(np.isfinite(cmap), cmap, np.nan)
    ax.imshow(shown, origin="upper", cmap="magma_r")
    ax.imshow(np.where(np.isinf(cmap), 1.0, np.nan), origin="upper", cmap="Greys", vmin=0, vmax=1)
    ax.plot(path[:, 0], path[:, 1], "c-", lw=2)
    ax.plot(*DRILL_START, "go")
    ax.plot(*DRILL_GOAL, "r*")
    ax.set_title(f"cost map from {p.name}'s fitted rules + planned drill path")
    fig.savefig(out_dir / "fig31_costmap_path.png", dpi=110)
    plt.close(fig)
    res["_plan"] = plan
    res["_cp_sat"] = {"n_solves": len(times), "mean_s": float(np.mean(times)), "max_s": float(np.max(times)),
                      "total_s": float(np.sum(times))}
    return res
