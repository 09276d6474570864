"""Recorder faults: torn index, lost index lines, two writers, corrupt/truncated files, bad index entries,
stray files, and kill -9 during recording (subprocesses)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from skillweave.core.episode import Episode
from skillweave.core.validation import InvalidInputError
from skillweave.data import DatasetReport, EpisodeRecorder, load_episodes

SRC = str(Path(__file__).resolve().parents[2] / "src")


def _episode(tag: int, n: int = 4) -> Episode:
    return Episode(
        {"observation.state": np.full((n, 3), float(tag)), "action": np.full((n, 2), tag, np.int64)},
        {"tag": tag},
    )


def _write(root: Path, tags) -> EpisodeRecorder:
    rec = EpisodeRecorder(root)
    for t in tags:
        rec.write(_episode(t))
    return rec


def _tags(eps: list[Episode]) -> list[int]:
    return [e.metadata["tag"] for e in eps]


def _index_lines(root: Path) -> list[str]:
    return (root / "index.jsonl").read_text().splitlines()


def test_torn_last_index_line_is_repaired_on_open_and_later_episodes_load(tmp_path):
    _write(tmp_path, [0, 1])
    index = tmp_path / "index.jsonl"
    lines = _index_lines(tmp_path)
    index.write_text(lines[0] + "\n" + lines[1][:17])  # crash while appending line 2
    rec = EpisodeRecorder(tmp_path)
    assert any("torn last line" in r for r in rec.repairs)
    # the file of episode 1 was complete, so the repair gives it its index line back
    assert any("re-indexed episode_000001" in r for r in rec.repairs)
    rec.write(_episode(2))
    report = DatasetReport()
    assert _tags(load_episodes(tmp_path, report=report, strict=True)) == [0, 1, 2]
    assert report.skipped == [] and report.bad == []


def test_finished_file_without_index_line_is_reindexed(tmp_path):
    _write(tmp_path, [0, 1])
    index = tmp_path / "index.jsonl"
    index.write_text(_index_lines(tmp_path)[0] + "\n")  # killed between rename and index append
    report = DatasetReport()
    assert _tags(load_episodes(tmp_path, report=report)) == [0]
    assert any("not in the index" in s for s in report.skipped)
    EpisodeRecorder(tmp_path)
    assert _tags(load_episodes(tmp_path, strict=True)) == [0, 1]


def test_two_recorders_on_one_folder_both_append(tmp_path):
    a, b = EpisodeRecorder(tmp_path), EpisodeRecorder(tmp_path)
    paths = [a.write(_episode(0)), b.write(_episode(1)), a.write(_episode(2)), b.write(_episode(3))]
    assert len({p.name for p in paths}) == 4  # nobody overwrote anybody
    assert sorted(_tags(load_episodes(tmp_path, strict=True))) == [0, 1, 2, 3]


_WRITER = textwrap.dedent(
    """
    import sys
    import numpy as np
    from skillweave.data import EpisodeRecorder
    root, run, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    rec = EpisodeRecorder(root)
    i = 0
    while n < 0 or i < n:
        tag = run * 1000 + i
        rec.start({"tag": tag})
        for t in range(12):
            rec.add({"observation.state": np.full(64, float(tag)), "img": np.full((16, 16, 3), t, np.uint8)})
        rec.finish(length=12)
        print(tag, flush=True)  # only after finish() returned: this episode must survive anything
        i += 1
    """
)


def _spawn(root: Path, run: int, n: int) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": SRC, "OMP_NUM_THREADS": "1"}
    return subprocess.Popen(
        [sys.executable, "-c", _WRITER, str(root), str(run), str(n)], stdout=subprocess.PIPE, text=True, env=env
    )


def test_two_writer_processes_lose_nothing(tmp_path):
    procs = [_spawn(tmp_path, run, 8) for run in (1, 2)]
    done = set()
    for p in procs:
        out, _ = p.communicate(timeout=60)
        assert p.returncode == 0
        done |= {int(x) for x in out.split()}
    assert len(done) == 16
    assert set(_tags(load_episodes(tmp_path, strict=True))) == done


def test_kill_9_during_recording_loses_no_finished_episode(tmp_path):
    rng = np.random.default_rng(0)
    done: set[int] = set()
    for run in range(4):
        p = _spawn(tmp_path, run, -1)
        assert p.stdout is not None
        done.add(int(p.stdout.readline()))  # wait until it records
        time.sleep(float(rng.uniform(0.05, 0.3)))
        p.send_signal(signal.SIGKILL)
        out, _ = p.communicate()
        done |= {int(x) for x in out.split()}
    EpisodeRecorder(tmp_path)  # the next writer's open repairs what the last kill left
    report = DatasetReport()
    eps = load_episodes(tmp_path, report=report, strict=True)
    assert done <= set(_tags(eps))  # every episode whose finish() returned is there
    assert len(_tags(eps)) == len(set(_tags(eps)))
    for e in eps:  # and each is whole: 12 frames, all from its own episode
        assert len(e) == 12 and (e["observation.state"] == e.metadata["tag"]).all()
    assert report.bad == [] and report.duplicates == []


def _flip_byte(path: Path, offset: int) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= 0x10
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("damage", ["bit flip", "truncated"])
def test_one_corrupt_episode_loads_the_others_and_reports_it(tmp_path, damage):
    _write(tmp_path, [0, 1, 2])
    victim = tmp_path / "episode_000001.safetensors"
    if damage == "bit flip":
        _flip_byte(victim, victim.stat().st_size - 3)  # inside the array data: still parses
    else:
        victim.write_bytes(victim.read_bytes()[:40])
    report = DatasetReport()
    with pytest.warns(UserWarning, match="skipped 1 bad episode"):
        eps = load_episodes(tmp_path, report=report)
    assert _tags(eps) == [0, 2] and report.n_episodes == 2
    assert len(report.bad) == 1 and "episode_000001.safetensors" in report.bad[0]
    with pytest.raises(InvalidInputError, match=r"episode_000001\.safetensors"):
        load_episodes(tmp_path, strict=True)


def test_old_episode_without_checksum_is_still_checked_for_truncation(tmp_path):
    _write(tmp_path, [0, 1])
    lines = [json.loads(x) for x in _index_lines(tmp_path)]
    for e in lines:
        del e["sha256"]  # a dataset written before checksums
    (tmp_path / "index.jsonl").write_text("".join(json.dumps(e) + "\n" for e in lines))
    report = DatasetReport()
    assert _tags(load_episodes(tmp_path, report=report, strict=True)) == [0, 1]
    assert report.unverified == ["episode_000000.safetensors", "episode_000001.safetensors"]
    victim = tmp_path / "episode_000001.safetensors"
    victim.write_bytes(victim.read_bytes()[:-5])
    with pytest.raises(InvalidInputError, match=r"episode_000001\.safetensors is unreadable"):
        load_episodes(tmp_path, strict=True)


def test_duplicated_index_lines_are_reported_and_loaded_once(tmp_path):
    _write(tmp_path, [0, 1])
    lines = _index_lines(tmp_path)
    (tmp_path / "index.jsonl").write_text("\n".join([lines[0], lines[1], lines[1], lines[0]]) + "\n")
    report = DatasetReport()
    assert _tags(load_episodes(tmp_path, report=report, strict=True)) == [0, 1]
    assert len(report.duplicates) == 2 and "identical" in report.duplicates[0]


@pytest.mark.parametrize("name", ["../outside.safetensors", "/etc/passwd", "sub/episode_000000.safetensors", ".."])
def test_index_entries_must_stay_inside_the_folder(tmp_path, name):
    root = tmp_path / "ds"
    _write(root, [0])
    (tmp_path / "outside.safetensors").write_bytes((root / "episode_000000.safetensors").read_bytes())
    with open(root / "index.jsonl", "a") as f:
        f.write(json.dumps({"file": name, "length": 4}) + "\n")
    with pytest.raises(InvalidInputError, match=r"line 2: field 'file' .* points outside the dataset folder"):
        load_episodes(root, strict=True)
    report = DatasetReport()
    with pytest.warns(UserWarning):
        assert _tags(load_episodes(root, report=report)) == [0]
    assert "outside" in report.bad[0]


@pytest.mark.parametrize(
    "line, field",
    [
        ("[1, 2]", "JSON object"),
        ('{"length": 4}', "'file'"),
        ('{"file": "episode_000000.safetensors"}', "'length'"),
        ('{"file": "episode_000000.safetensors", "length": 4, "sha256": "abc"}', "'sha256'"),
        ("{not json", "not valid JSON"),
    ],
)
def test_malformed_index_lines_name_line_and_field(tmp_path, line, field):
    _write(tmp_path, [0])
    with open(tmp_path / "index.jsonl", "a") as f:
        f.write(line + "\n")
    with pytest.raises(InvalidInputError, match=f"line 2.*{field}|line 2 is {field}"):
        load_episodes(tmp_path, strict=True)


def test_stray_files_do_not_break_the_recorder(tmp_path):
    _write(tmp_path, [0])
    (tmp_path / "episode_final.safetensors").write_text("notes")
    (tmp_path / "episode_000007.safetensors.bak").write_text("backup")
    (tmp_path / "episode_000009.safetensors").mkdir()
    (tmp_path / "README.txt").write_text("my demos")
    rec = EpisodeRecorder(tmp_path)
    assert rec.write(_episode(1)).name == "episode_000001.safetensors"
    assert _tags(load_episodes(tmp_path, strict=True)) == [0, 1]
    assert (tmp_path / "README.txt").read_text() == "my demos"  # not ours: left alone


def test_dataset_folder_that_is_a_file_is_rejected(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(InvalidInputError, match="is a file"):
        EpisodeRecorder(tmp_path / "f")
