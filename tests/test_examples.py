"""The worked example of a user's own task (examples/taxi.py, docs/user-task.md) runs and composes."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import torch

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_taxi_example_composes_user_skills_on_held_out_seeds(capsys):
    torch.set_num_threads(1)
    taxi = _load("taxi")
    user_lines = [ln for ln in (EXAMPLES / "taxi.py").read_text().splitlines() if ln.strip()]
    assert len(user_lines) <= 60  # "a user's own task in a few lines"
    rate, traces = taxi.main(n_demos=5, n_collect=60, n_eval=30)
    assert rate >= 0.9
    assert "composed success rate on 30 held-out seeds" in capsys.readouterr().out
    # the traces are the library's: Eq. 10 choices with their timing, and zero-step exits are not faults
    assert all(r.decide_ms > 0 for t in traces for r in t.decisions)
    assert not any(f["status"] == "error" for t in traces for f in t.faults)
    chosen = {r.chosen for t in traces for r in t.decisions}
    assert chosen == set(taxi.NAMES)


def test_top_level_exports_resolve_without_torch_until_used():
    import subprocess
    import sys

    code = ("import sys, skillweave as s; from skillweave import Skill, Composer, GymStateEncoder, ComposedSkill; "
            "assert 'torch' not in sys.modules; [getattr(s, n) for n in s.__all__]; print(len(s.__all__))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert int(out.stdout) >= 20
