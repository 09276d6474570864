"""The gear task layer: the shipped model set is checked file by file, a composed run works from it, the
demonstrations' phases select training frames, and the summaries count what the reproduction reports."""

import shutil

import numpy as np
import pytest

from skillweave.compose.diagnostics import wasted_activations
from skillweave.compose.trace import DecisionRecord, Outcome, Trace
from skillweave.core.episode import STATE, Episode
from skillweave.core.validation import InvalidInputError
from skillweave.tasks.gear import metrics
from skillweave.tasks.gear.demonstrator import DELTA, FRAME_KEYS, PHASE, PHASES, phase_episodes
from skillweave.tasks.gear.encoder import HEAD, WRIST
from skillweave.tasks.gear.models import ASSET_ROLES, ASSETS, asset_paths, export_assets, load_models


@pytest.fixture
def assets(tmp_path):
    dest = tmp_path / "assets"
    shutil.copytree(ASSETS, dest)
    return dest


def test_asset_loader_names_a_missing_or_corrupt_file(assets):
    paths = asset_paths(assets)
    assert set(paths) == set(ASSET_ROLES) and all(p.exists() for p in paths.values())
    weights = paths["gse_head"] / "model.safetensors"
    raw = bytearray(weights.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    weights.write_bytes(bytes(raw))
    with pytest.raises(InvalidInputError, match=r"gse_head-\w+/model.safetensors is corrupt"):
        asset_paths(assets)
    (paths["dmp_move"] / "config.json").unlink()
    shutil.copy2(ASSETS / weights.relative_to(assets), weights)
    with pytest.raises(InvalidInputError, match=r"dmp_move-\w+/config.json is missing"):
        asset_paths(assets)
    (assets / "manifest.json").unlink()
    with pytest.raises(InvalidInputError, match=r"manifest\.json is missing"):
        asset_paths(assets)


def test_shipped_models_load_and_export_with_a_manifest(tmp_path):
    paths = asset_paths()
    m = load_models(paths, horizon=10)
    assert m.gse is not None and m.initiation is not None and len(m.dynamics) == 9
    assert m.encoder.spec.dim == 8 + 8 + 16 and not m.encoder.spec.binary
    obs = {HEAD: np.zeros((64, 64, 3), np.uint8), WRIST: np.zeros((64, 64, 3), np.uint8)}
    z = m.encoder.encode(obs)
    assert z.shape == (32,) and 0.0 <= float(m.gse.score(z[None])[0]) <= 1.0
    out = export_assets(paths, tmp_path / "copy")
    assert asset_paths(out).keys() == paths.keys()


def test_composed_demo_runs_from_the_shipped_models(tmp_path):
    from skillweave.tasks.gear.figures import composed_demo

    g = composed_demo(asset_paths(), tmp_path, seed=6000)
    seq = g["sequence"]
    assert g["success"] and seq[0].endswith("_pick") and seq[1].endswith("_move") and seq[-1].endswith("_insert")
    assert (tmp_path / g["video"]).stat().st_size > 0 and (tmp_path / "gear-assembly-trace.json").exists()


def test_phase_episodes_select_the_frames_of_one_phase():
    T = 12
    phases = np.array([0] * 5 + [1] * 4 + [2] * 2 + [3])
    d = Episode({HEAD: np.zeros((T, 8, 8, 3), np.uint8), WRIST: np.zeros((T, 8, 8, 3), np.uint8),
                 STATE: np.arange(T, dtype=np.float32)[:, None].repeat(16, 1), DELTA: np.zeros((T, 8), np.float32),
                 PHASE: phases}, {"seed": 3, f"{PHASE}_names": list(PHASES)})
    (pick,) = phase_episodes([d], "pick", stride=2)
    assert sorted(pick.features) == sorted(FRAME_KEYS) and pick[STATE][:, 0].tolist() == [0, 2, 4]
    assert phase_episodes([d], "seated") == []  # one frame is not a training episode
    assert len(phase_episodes([d], None)[0]) == T


class _Score:
    def score(self, s):
        return np.asarray(s, float)[:, 0]


def _trace(steps, success):
    t = Trace(skills=["a", "b"], success=success)
    for i, (name, g0, g1, status) in enumerate(steps):
        t.decisions.append(DecisionRecord(i, [g0], {}, {}, {}, {}, name, outcome=Outcome(status, 5, [g1])))
    return t


def test_wasted_activations_count_stalls_and_repeats_after_a_failed_activation():
    tr = _trace([("a", 0.1, 0.4, "success"), ("b", 0.4, 0.4, "timeout"), ("b", 0.4, 0.5, "success"),
                 ("a", 0.5, 0.9, "success")], success=True)
    assert wasted_activations(tr, _Score()) == 1  # the stalled b
    assert wasted_activations(tr, _Score(), repeats=True) == 2  # ... and b re-selected right after it timed out
    last = _trace([("b", 0.4, 0.4, "timeout"), ("b", 0.4, 1.0, "success")], success=True)
    assert wasted_activations(last, _Score(), repeats=True) == 1  # the goal-reaching activation never counts


def test_tables_from_trial_rows():
    rows = [{"kind": "subtask", "method": "MP", "task": t, "success": t != "insert", "status": "success"}
            for t in ("pick", "move", "insert")]
    rows += [{"kind": "full", "method": "MP", "task": "full", "success": False, "status": ["success", "violation"]}]
    table = metrics.method_rows(rows, ["MP"])
    assert table["MP"] == {"pick": 1.0, "move": 1.0, "insert": 0.0, "full": 0.0}
    assert metrics.shield_violations(rows) == {"MP": {"full": 1}}
    comp = [{"success": True, "sequence": ["MP_pick", "MP_move", "CNN_insert"], "faults": [], "decide_ms": [1.0],
             "wasted": 0},
            {"success": False, "sequence": ["CNN_pick", "MP_move"], "faults": [], "decide_ms": [3.0], "wasted": 2}]
    row = metrics.composed_row(comp)
    assert (row["full"], row["pick"], row["move"], row["insert"], row["trials"]) == (0.5, 1.0, 0.5, 0.5, 2)
    assert row["wilson95"][0] < 0.5 < row["wilson95"][1]
    seq = metrics.sequence_summary(comp)
    assert seq["sequence_starts_mp_mp_cnn"] == 0.5 and seq["decide_ms_median"] == 2.0
    w = metrics.wasted_summary(comp)
    assert w["mean"] == 1.0 and w["total"] == 2 and w["activations_mean"] == 2.5
    sel = [{"decisions": 3, "agreements": 2, "disagreements": [{"seed": 1}],
            "per_skill": {"MP_pick": {"probes": 2, "predicted_failure": 0.1, "observed_failure": 0.0,
                                      "end_error": 1.0, "copy_last_error": 2.0}}}]
    s = metrics.selection_summary(sel, {0: sel})
    assert s["decision_agreement"] == pytest.approx(2 / 3) and s["per_skill"]["MP_pick"]["probes"] == 2
