"""Property-based tests (hypothesis): whatever bytes or JSON the loaders are fed, they either load real data
or raise InvalidInputError; never another exception, never silently wrong data. Small example counts keep
each test around a second or two."""

from __future__ import annotations

import contextlib
import io
import json
import shutil
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from skillweave.cli import build_parser
from skillweave.compose import Composer, ComposerConfig, Trace
from skillweave.core import IdentityEncoder, InvalidInputError
from skillweave.core.episode import Episode
from skillweave.data import DatasetReport, EpisodeRecorder, load_episodes
from skillweave.dynamics import MLPDynamics
from skillweave.networks.checkpoint import NORMALIZATION_HASH_KEY, file_sha256
from skillweave.scoring import GoalScoreEstimator, GSEConfig
from skillweave.scoring.oracle import ProgressOracle
from skillweave.tasks.random_walk.env import RandomWalkEnv
from skillweave.tasks.random_walk.library import make_thesis_skills

FAST = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-5, 5) | st.floats(allow_nan=False, width=32) | st.text(max_size=4),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3),
    max_leaves=8,
)


# -- trace loader ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def trace_doc() -> dict[str, Any]:
    trace = Composer(make_thesis_skills(5), ProgressOracle(1, 6), IdentityEncoder(),
                     ComposerConfig(n_samples=2)).run(RandomWalkEnv(5), seed=2)
    return json.loads(trace.to_json())


def _leaf_paths(doc: Any, prefix: tuple = ()) -> list[tuple]:
    if isinstance(doc, dict):
        return [prefix] + [p for k, v in doc.items() for p in _leaf_paths(v, (*prefix, k))]
    if isinstance(doc, list):
        return [prefix] + [p for i, v in enumerate(doc) for p in _leaf_paths(v, (*prefix, i))]
    return [prefix]


@settings(FAST, max_examples=15)
@given(data=st.data(), value=json_values)
def test_trace_loader_accepts_or_names_the_problem(trace_doc, data, value):
    """Replace any node of a real trace by any JSON value: a Trace or an InvalidInputError, nothing else."""
    paths = [p for p in _leaf_paths(trace_doc) if p]
    path = data.draw(st.sampled_from(paths))
    doc = json.loads(json.dumps(trace_doc))
    node = doc
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    try:
        back = Trace.from_dict(doc, where="t.json")
    except InvalidInputError as e:
        assert str(e).startswith("t.json: ")
        return
    # Whatever was accepted serialises and reloads to the same document (no silent coercion drift).
    assert Trace.from_dict(json.loads(back.to_json())).to_dict() == back.to_dict()


@FAST
@given(value=json_values)
def test_trace_loader_on_arbitrary_json(value):
    try:
        Trace.from_dict(value)
    except InvalidInputError:
        pass


# -- checkpoint loader -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def gse_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("gse") / "g"
    demos = [Episode({"observation.state": np.stack([np.linspace(0, 1, t), np.linspace(1, 0, t)], 1)})
             for t in (10, 14)]
    gse = GoalScoreEstimator(GSEConfig(feature_keys=("observation.state",), epochs=1, n_mixtures=2))
    gse.fit(demos)
    return gse.save(d)


def _clone(src: Path, dst: Path) -> Path:
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(src, dst)
    return dst


@FAST
@given(name=st.sampled_from(["model.safetensors", "config.json", "normalization.json"]), data=st.data())
def test_checkpoint_loader_refuses_any_truncation_or_bit_flip(gse_dir, tmp_path, name, data):
    d = _clone(gse_dir, tmp_path / "c")
    raw = bytearray((d / name).read_bytes())
    if data.draw(st.booleans(), label="truncate"):
        raw = raw[: data.draw(st.integers(0, len(raw) - 1), label="keep")]
    else:
        pos = data.draw(st.integers(0, len(raw) - 1), label="byte")
        raw[pos] ^= 1 << data.draw(st.integers(0, 7), label="bit")
    (d / name).write_bytes(bytes(raw))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a flip inside config.json's hash key drops it: a warning
        try:
            GoalScoreEstimator.load(d)
        except InvalidInputError:
            return
    # Only config.json can survive a flip: then it changed a setting the weights do not depend on.
    assert name == "config.json"


@FAST
@given(stats=json_values)
def test_checkpoint_loader_on_arbitrary_normalization_json(gse_dir, tmp_path, stats):
    d = _clone(gse_dir, tmp_path / "c")
    (d / "normalization.json").write_text(json.dumps(stats))
    cfg = json.loads((d / "config.json").read_text())
    cfg[NORMALIZATION_HASH_KEY] = file_sha256(d / "normalization.json")  # consistent but wrong stats
    (d / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(InvalidInputError):
        GoalScoreEstimator.load(d)


@FAST
@given(stats=st.dictionaries(st.sampled_from(["in_mean", "in_std", "out_scale"]),
                             st.lists(st.floats(-2, 2, width=32), min_size=1, max_size=4), min_size=1))
def test_mlp_dynamics_loads_only_well_shaped_positive_stats(tmp_path, stats):
    m = MLPDynamics(3, 4)
    for k, v in stats.items():
        setattr(m, k, np.asarray(v, np.float32))
    d = m.save(tmp_path / "m")
    ok = all(len(v) == 3 and (k == "in_mean" or min(v) > 0) for k, v in stats.items())
    if ok:
        again = MLPDynamics.load(d)
        np.testing.assert_array_equal(again.in_std, m.in_std)
    else:
        with pytest.raises(InvalidInputError, match="MLPDynamics checkpoint"):
            MLPDynamics.load(d)


# -- CLI arguments -----------------------------------------------------------------------------------------
@settings(max_examples=40, deadline=None)
@given(text=st.one_of(st.integers(-10**6, 10**6).map(str), st.text(max_size=6)))
def test_cli_seeds_parse_only_positive_integers(text):
    try:
        expected = int(text)
    except ValueError:
        expected = None
    if text.startswith("-") and expected is None:
        return  # argparse reads "-x" as an option, not a value: a different (still clean) usage error
    stderr = io.StringIO()
    try:
        with contextlib.redirect_stderr(stderr):
            args = build_parser().parse_args(["reproduce", "random-walk", f"--seeds={text}"])
    except SystemExit as e:
        assert e.code == 2
        err = stderr.getvalue()
        assert "--seeds" in err and "Traceback" not in err
        assert expected is None or expected < 1
        return
    assert expected is not None and expected >= 1 and args.seeds == expected


# -- dataset loader ----------------------------------------------------------------------------------------
def _episode(tag: int) -> Episode:
    return Episode({"observation.state": np.full((3, 2), float(tag))}, {"tag": tag})


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("ds") / "d"
    rec = EpisodeRecorder(root)
    for tag in range(3):
        rec.write(_episode(tag))
    return root


@FAST
@given(data=st.data())
def test_dataset_loader_returns_only_intact_episodes(dataset, tmp_path, data):
    """Corrupt any one file of a dataset: what loads equals what was recorded; the rest is reported."""
    root = _clone(dataset, tmp_path / "d")
    files = sorted(p.name for p in root.iterdir() if p.name != ".lock")
    name = data.draw(st.sampled_from(files), label="file")
    raw = bytearray((root / name).read_bytes())
    if data.draw(st.booleans(), label="truncate"):
        raw = raw[: data.draw(st.integers(0, len(raw) - 1), label="keep")]
    else:
        raw[data.draw(st.integers(0, len(raw) - 1), label="byte")] ^= 1 << data.draw(st.integers(0, 7), label="bit")
    (root / name).write_bytes(bytes(raw))
    report = DatasetReport()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            eps = load_episodes(root, report=report)
        except InvalidInputError:
            return  # e.g. every entry damaged: refused with a message, nothing wrong returned
    for ep in eps:
        tag = ep.metadata["tag"]
        np.testing.assert_array_equal(ep["observation.state"], _episode(tag)["observation.state"])
    assert len(eps) + len(report.bad) + len(report.skipped) + len(report.duplicates) >= 1
    if len(eps) < 3:
        assert report.bad or report.skipped  # every missing episode is accounted for
