"""Loading traces: corrupt or wrongly shaped JSON gives one clear line naming file and field, exit code 2."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from skillweave.cli import main
from skillweave.compose import Composer, ComposerConfig, Trace
from skillweave.core import IdentityEncoder, InvalidInputError
from skillweave.scoring.oracle import ProgressOracle
from skillweave.tasks.random_walk.env import RandomWalkEnv
from skillweave.tasks.random_walk.library import make_thesis_skills


@pytest.fixture(scope="module")
def trace_doc() -> dict[str, Any]:
    trace = Composer(make_thesis_skills(9), ProgressOracle(1, 10), IdentityEncoder(),
                     ComposerConfig(n_samples=2)).run(RandomWalkEnv(9), seed=1)
    return json.loads(trace.to_json())


def _set(doc: dict[str, Any], path: list[Any], value: Any) -> dict[str, Any]:
    doc = json.loads(json.dumps(doc))
    node = doc
    for key in path[:-1]:
        node = node[key]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return doc


_DELETE = object()

BAD = [
    (["decisions"], _DELETE, "missing field 'decisions'"),
    (["decisions"], {"0": 1}, "field decisions must be a list"),
    (["skills", 0], 3, r"field skills\[0\] must be a string"),
    (["success"], "yes", "field success must be true/false"),
    (["decisions", 0, "state"], "1", r"field decisions\[0\]\.state must be a list"),
    (["decisions", 0, "state", 0], None, r"field decisions\[0\]\.state\[0\] must be a number"),
    (["decisions", 0, "outcome", "steps"], 2.5, r"field decisions\[0\]\.outcome\.steps must be an integer"),
    (["decisions", 0, "outcome", "status"], _DELETE, r"missing field decisions\[0\]\.outcome\.status"),
    (["decisions", 0, "chosen"], 1, r"decisions\[0\]\.chosen must be a string"),
    (["decisions", 0, "surprise"], 1, r"unknown field\(s\) \['surprise'\] in decisions\[0\]"),
    (["decisions", 0, "applicable"], [], r"decisions\[0\]\.applicable must be an object"),
    (["seed"], "zero", "field seed must be an integer"),
]


@pytest.mark.parametrize(("path", "value", "match"), BAD)
def test_wrongly_shaped_trace_names_the_field(tmp_path, trace_doc, path, value, match):
    p = tmp_path / "t.json"
    p.write_text(json.dumps(_set(trace_doc, path, value)))
    with pytest.raises(InvalidInputError, match=match) as e:
        Trace.load(p)
    assert str(p) in str(e.value)


def test_valid_trace_round_trips(tmp_path, trace_doc):
    p = tmp_path / "t.json"
    p.write_text(json.dumps(trace_doc))
    back = Trace.load(p)
    assert json.loads(back.to_json()) == trace_doc


def _cli(p: Path, capsys, *extra: str) -> tuple[int, str, str]:
    code = main(["inspect", "trace", str(p), *extra])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("text", ["{\"skills\": [", "", "\x00\x01garbage", "[1, 2, 3]", "null"])
def test_inspect_trace_on_corrupt_json_exits_2_with_one_line(tmp_path, capsys, text):
    p = tmp_path / "t.json"
    p.write_text(text)
    code, out, err = _cli(p, capsys)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and str(p) in err and "Traceback" not in err
    assert not (tmp_path / "t.png").exists()


def test_inspect_trace_on_wrong_shape_and_bad_dim(tmp_path, capsys, trace_doc):
    p = tmp_path / "t.json"
    p.write_text(json.dumps(_set(trace_doc, ["decisions", 0, "outcome", "state_after"], "x")))
    code, _, err = _cli(p, capsys)
    assert code == 2 and "decisions[0].outcome.state_after" in err
    p.write_text(json.dumps(trace_doc))
    code, _, err = _cli(p, capsys, "--dim", "4")
    assert code == 2 and "--dim 4 is outside the planning state (size 1)" in err
    assert _cli(p, capsys)[0] == 0 and (tmp_path / "t.png").exists()


def test_inspect_trace_on_binary_file(tmp_path, capsys):
    p = tmp_path / "t.json"
    p.write_bytes(b"\xff\xfe\xfa")
    code, _, err = _cli(p, capsys)
    assert code == 2 and "is not valid JSON" in err
