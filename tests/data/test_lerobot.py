"""LeRobotDataset v3.0: own -> LeRobot -> own exactly, and a dataset written by plain pyarrow code that
follows the published layout loads, validates and fits a Goal Score Estimator."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import torch
from PIL import Image

from skillweave.core.episode import Episode
from skillweave.core.validation import InvalidInputError
from skillweave.data.lerobot import read_lerobot, write_lerobot
from skillweave.scoring import GoalScoreEstimator, GSEConfig, spearman

torch.set_num_threads(1)


def _own_episodes(rng: np.random.Generator) -> list[Episode]:
    eps = []
    for i, T in enumerate((6, 9, 7)):
        eps.append(
            Episode(
                {
                    "observation.state": rng.normal(size=(T, 3)),
                    "observation.images.top": rng.integers(0, 256, (T, 8, 6, 3), dtype=np.uint8),
                    "observation.images.depth": rng.integers(0, 256, (T, 5, 4, 1), dtype=np.uint8),
                    "action": rng.normal(size=(T, 2)).astype(np.float32),
                    "next.reward": rng.normal(size=T),
                    "intervention": rng.random(T) < 0.4,
                    "skill": rng.integers(0, 3, T),
                    "observation.count": rng.integers(0, 9, (T, 1)).astype(np.int32),
                },
                {"task": ["insert the gear", "stack"][i % 2], "seed": i, "skill_names": ["mp", "dmp", "cnn"]},
            )
        )
    return eps


def test_lerobot_roundtrip_is_exact(tmp_path):
    eps = _own_episodes(np.random.default_rng(0))
    root = write_lerobot(eps, tmp_path / "ds", fps=15, robot_type="panda")
    back = read_lerobot(root)
    assert len(back) == len(eps)
    for a, b in zip(eps, back):
        assert a.metadata == b.metadata
        assert sorted(a.features) == sorted(b.features)
        for k, v in a.features.items():
            assert b[k].dtype == v.dtype and b[k].shape == v.shape, k
            np.testing.assert_array_equal(b[k], v, err_msg=k)


def test_lerobot_files_follow_the_v3_layout(tmp_path):
    eps = _own_episodes(np.random.default_rng(1))
    root = write_lerobot(eps, tmp_path / "ds", fps=15)
    info = json.loads((root / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 15
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (3, 22, 2)
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["chunks_size"] == 1000 and info["splits"] == {"train": "0:3"}
    f = info["features"]
    assert f["observation.images.top"] == {
        "dtype": "image",
        "shape": [8, 6, 3],
        "names": ["height", "width", "channels"],
    }
    assert f["intervention"]["dtype"] == "bool" and f["skill"]["dtype"] == "string"
    assert f["action"] == {"dtype": "float32", "shape": [2], "names": None}
    for k in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        assert k in f
    data = pq.read_table(root / "data/chunk-000/file-000.parquet")
    assert data.schema.field("observation.images.top").type == pa.struct(
        [("bytes", pa.binary()), ("path", pa.string())]
    )
    png = data.column("observation.images.top")[0].as_py()["bytes"]
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert data.column("skill").to_pylist()[:6] == [["mp", "dmp", "cnn"][c] for c in eps[0]["skill"]]
    np.testing.assert_allclose(data.column("timestamp").to_numpy()[:3], [0, 1 / 15, 2 / 15], rtol=1e-6)
    assert data.column("index").to_pylist() == list(range(22))
    rows = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [(r["dataset_from_index"], r["dataset_to_index"], r["length"]) for r in rows] == [
        (0, 6, 6),
        (6, 15, 9),
        (15, 22, 7),
    ]
    assert rows[1]["tasks"] == ["stack"] and rows[0]["data/file_index"] == 0
    tasks = pq.read_table(root / "meta/tasks.parquet").to_pydict()
    assert tasks == {"task_index": [0, 1], "task": ["insert the gear", "stack"]}
    stats = json.loads((root / "meta/stats.json").read_text())
    state = np.concatenate([e["observation.state"] for e in eps])
    np.testing.assert_allclose(stats["observation.state"]["mean"], state.mean(0))
    np.testing.assert_allclose(stats["observation.state"]["std"], state.std(0))
    assert stats["observation.state"]["count"] == [22]
    assert np.asarray(stats["observation.images.top"]["mean"]).shape == (3, 1, 1)


def _png(img: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG")
    return buf.getvalue()


QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}


def _lerobot_stats(x: np.ndarray, image: bool = False) -> dict[str, list]:
    """Statistics as LeRobot's compute_episode_stats stores them: a vector's per dimension, a (T,) scalar's
    with shape (1,), an image's per channel over [0, 1] with shape (C, 1, 1); count (1,)."""
    if image:
        x = x.transpose(0, 3, 1, 2).astype(np.float64) / 255.0
        axes, keep = (0, 2, 3), True
    else:
        x = np.asarray(x, np.float64)
        axes, keep = 0, x.ndim == 1
    out = {
        "min": x.min(axes, keepdims=keep),
        "max": x.max(axes, keepdims=keep),
        "mean": x.mean(axes, keepdims=keep),
        "std": x.std(axes, keepdims=keep),
        **{k: np.quantile(x, q, axis=axes, keepdims=keep) for k, q in QUANTILES.items()},
    }
    if image:
        out = {k: v[0] for k, v in out.items()}
    return {**{k: v.tolist() for k, v in out.items()}, "count": [len(x)]}


def _write_foreign_lerobot(root: Path, states: list[np.ndarray], nan_at: tuple[int, int] | None = None) -> None:
    """A v3.0 dataset laid out as LeRobot writes it, with plain pyarrow and pandas (not skillweave's writer):
    episodes 0-1 in data/chunk-000/file-000, episode 2 on in file-001; PNG images (struct bytes/path);
    variable-length list actions as older `datasets` writes them; the `huggingface` schema metadata;
    episode rows with offsets and stats/<key>/<stat> of every numeric feature; tasks.parquet a pandas
    frame indexed by `task`; stats.json; info.json without a video_path (no video features)."""
    fps = 10
    image_type = pa.struct([("bytes", pa.binary()), ("path", pa.string())])
    files: dict[int, list[pa.Table]] = {0: [], 1: []}
    ep_rows, start, all_cols = [], 0, []
    for e, s in enumerate(states):
        T = len(s)
        s = s.astype(np.float32).copy()
        if nan_at is not None and nan_at[0] == e:
            s[nan_at[1], 0] = np.nan
        pixels = np.stack([np.full((4, 4, 3), int(255 * t / (T - 1)), np.uint8) for t in range(T)])
        cols = {
            "observation.state": s,
            "action": np.array([[0.1 * t, 0.0] for t in range(T)], np.float32),
            "next.done": np.arange(T) == T - 1,
            "timestamp": np.arange(T, dtype=np.float32) / fps,
            "frame_index": np.arange(T, dtype=np.int64),
            "episode_index": np.full(T, e, dtype=np.int64),
            "index": np.arange(start, start + T, dtype=np.int64),
            "task_index": np.zeros(T, dtype=np.int64),
        }
        all_cols.append((cols, pixels))
        file_index = 0 if e < 2 else 1
        files[file_index].append(
            pa.table(
                {
                    "observation.state": pa.FixedSizeListArray.from_arrays(pa.array(s.ravel()), 2),
                    "observation.images.front": pa.array(
                        [{"bytes": _png(p), "path": f"frame_{t:06d}.png"} for t, p in enumerate(pixels)], image_type
                    ),
                    "action": pa.array(cols["action"].tolist(), pa.list_(pa.float32())),
                    "next.done": pa.array(cols["next.done"]),
                    "language_instruction": pa.array(["approach" if t < T // 2 else "grasp" for t in range(T)]),
                    **{k: pa.array(cols[k]) for k in ("timestamp", "frame_index", "episode_index", "index")},
                    "task_index": pa.array(cols["task_index"]),
                }
            )
        )
        stats = {k: _lerobot_stats(v) for k, v in cols.items()}
        stats["observation.images.front"] = _lerobot_stats(pixels, image=True)
        ep_rows.append(
            {
                "episode_index": e,
                "tasks": ["reach the goal"],
                "length": T,
                "data/chunk_index": 0,
                "data/file_index": file_index,
                "dataset_from_index": start,
                "dataset_to_index": start + T,
                **{f"stats/{k}/{name}": v for k, st in stats.items() for name, v in st.items()},
                "meta/episodes/chunk_index": 0,
                "meta/episodes/file_index": 0,
            }
        )
        start += T
    value = {"float32": {"dtype": "float32", "_type": "Value"}, "int64": {"dtype": "int64", "_type": "Value"}}
    hf_features = {
        "observation.state": {"feature": value["float32"], "length": 2, "_type": "Sequence"},
        "observation.images.front": {"_type": "Image"},
        "action": {"feature": value["float32"], "_type": "Sequence"},
        "next.done": {"dtype": "bool", "_type": "Value"},
        "language_instruction": {"dtype": "string", "_type": "Value"},
        "timestamp": value["float32"],
        **{k: value["int64"] for k in ("frame_index", "episode_index", "index", "task_index")},
    }
    (root / "data/chunk-000").mkdir(parents=True, exist_ok=True)
    for i, tables in files.items():
        table = pa.concat_tables(tables)
        table = table.replace_schema_metadata({"huggingface": json.dumps({"info": {"features": hf_features}})})
        pq.write_table(table, root / f"data/chunk-000/file-{i:03d}.parquet", compression="snappy")
    (root / "meta/episodes/chunk-000").mkdir(parents=True)
    pq.write_table(pa.Table.from_pylist(ep_rows), root / "meta/episodes/chunk-000/file-000.parquet")
    pd.DataFrame({"task_index": [0]}, index=pd.Index(["reach the goal"], name="task")).to_parquet(
        root / "meta/tasks.parquet"
    )
    whole = {k: np.concatenate([c[k] for c, _ in all_cols]) for k in all_cols[0][0]}
    dataset_stats = {k: _lerobot_stats(v) for k, v in whole.items()}
    dataset_stats["observation.images.front"] = _lerobot_stats(np.concatenate([p for _, p in all_cols]), image=True)
    scalar = {"dtype": "int64", "shape": [1], "names": None}
    info = {
        "codebase_version": "v3.0",
        "robot_type": "so100",
        "total_episodes": len(states),
        "total_frames": start,
        "total_tasks": 1,
        "chunks_size": 1000,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200,
        "fps": fps,
        "splits": {"train": f"0:{len(states)}"},
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": None,
        "features": {
            "observation.state": {"dtype": "float32", "shape": [2], "names": ["x", "y"]},
            "observation.images.front": {
                "dtype": "image",
                "shape": [4, 4, 3],
                "names": ["height", "width", "channels"],
            },
            "action": {"dtype": "float32", "shape": [2], "names": ["vx", "vy"]},
            "next.done": {"dtype": "bool", "shape": [1], "names": None},
            "language_instruction": {"dtype": "string", "shape": [1], "names": None},
            "timestamp": {"dtype": "float32", "shape": [1], "names": None},
            "frame_index": scalar,
            "episode_index": scalar,
            "index": scalar,
            "task_index": scalar,
        },
    }
    (root / "meta/info.json").write_text(json.dumps(info, indent=4))
    (root / "meta/stats.json").write_text(json.dumps(dataset_stats, indent=4))


def _progress_states(rng: np.random.Generator, lengths=(30, 42, 36, 48, 40)) -> list[np.ndarray]:
    out = []
    for T in lengths:
        s = np.linspace(0, 1, T)
        out.append(np.stack([s, np.sin(2 * s)], 1) + rng.normal(0, 0.01, (T, 2)))
    return out


def test_lerobot_dataset_from_another_writer_loads_and_fits_gse(tmp_path):
    rng = np.random.default_rng(0)
    states = _progress_states(rng)
    _write_foreign_lerobot(tmp_path, states)
    eps = read_lerobot(tmp_path)
    assert [len(e) for e in eps] == [30, 42, 36, 48, 40]
    assert eps[2].metadata == {
        "episode_index": 2,
        "task": "reach the goal",
        "language_instruction_names": ["approach", "grasp"],
    }
    assert eps[2]["language_instruction"].tolist() == [0] * 18 + [1] * 18
    # an imported string feature goes out as a string feature again, and comes back the same
    again = read_lerobot(write_lerobot(eps, tmp_path / "again", fps=10))
    info = json.loads((tmp_path / "again/meta/info.json").read_text())
    assert info["features"]["language_instruction"]["dtype"] == "string"
    assert again[2].metadata == eps[2].metadata
    np.testing.assert_array_equal(again[2]["language_instruction"], eps[2]["language_instruction"])
    np.testing.assert_array_equal(eps[3]["observation.state"], states[3].astype(np.float32))
    assert (
        eps[0]["observation.images.front"].shape == (30, 4, 4, 3)
        and eps[0]["observation.images.front"][-1, 0, 0, 0] == 255
    )
    assert eps[1]["action"].shape == (42, 2) and eps[1]["next.done"].tolist() == [False] * 41 + [True]
    gse = GoalScoreEstimator(GSEConfig(feature_keys=("observation.state",), epochs=60, n_mixtures=8))
    gse.fit(eps[:4])
    held = eps[4]
    assert spearman(gse.score(held["observation.state"]), held.progress()) > 0.9


def test_lerobot_reader_names_episode_and_field_of_bad_data(tmp_path):
    rng = np.random.default_rng(0)
    _write_foreign_lerobot(tmp_path / "nan", _progress_states(rng, (5, 6, 7)), nan_at=(1, 3))
    with pytest.raises(InvalidInputError, match=r"episode 1.*'observation.state'.*frame 3"):
        read_lerobot(tmp_path / "nan")
    # episode 1 claims more frames than the data file holds for it: the boundary is broken
    root = tmp_path / "len"
    _write_foreign_lerobot(root, _progress_states(rng, (5, 6, 7)))
    path = root / "meta/episodes/chunk-000/file-000.parquet"
    rows = pq.read_table(path).to_pylist()
    rows[1]["length"] = 9
    pq.write_table(pa.Table.from_pylist(rows), path)
    with pytest.raises(InvalidInputError, match=r"episode 1: 6 rows .* its length is 9"):
        read_lerobot(root)
    info = json.loads((root / "meta/info.json").read_text())
    info["codebase_version"] = "v2.1"
    (root / "meta/info.json").write_text(json.dumps(info))
    with pytest.raises(InvalidInputError, match="only v3"):
        read_lerobot(root)
    with pytest.raises(InvalidInputError, match=r"meta/info\.json is missing"):
        read_lerobot(tmp_path / "nowhere")


def test_lerobot_writer_rejects_what_it_cannot_store(tmp_path):
    ep = Episode({"observation.grid": np.zeros((4, 3, 3)), "action": np.zeros((4, 2))})
    with pytest.raises(InvalidInputError, match=r"'observation\.grid' has per-frame shape"):
        write_lerobot([ep], tmp_path / "a")
    with pytest.raises(InvalidInputError, match="reserved by LeRobot"):
        write_lerobot([Episode({"timestamp": np.zeros(4)})], tmp_path / "b")
    mixed = [Episode({"action": np.zeros((4, 2))}), Episode({"action": np.zeros((4, 3))})]
    with pytest.raises(InvalidInputError, match=r"episode 1: feature 'action'"):
        write_lerobot(mixed, tmp_path / "c")


def _smooth_frames(T: int, offset: int = 0) -> np.ndarray:
    """RGB frames whose brightness encodes the frame number (smooth, so H.264 keeps it)."""
    v = (np.arange(offset, offset + T) * 12 + 20).astype(np.uint8)
    return np.broadcast_to(v[:, None, None, None], (T, 16, 24, 3)).copy()


def test_lerobot_video_features_roundtrip_close(tmp_path):
    eps = [
        Episode({"observation.images.head": _smooth_frames(T, i), "action": np.full((T, 2), float(i))}, {"seed": i})
        for i, T in enumerate((5, 7))
    ]
    root = write_lerobot(eps, tmp_path / "ds", fps=10, video=True)
    info = json.loads((root / "meta/info.json").read_text())
    assert info["features"]["observation.images.head"]["dtype"] == "video"
    assert info["video_path"] == "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
    assert (root / "videos/observation.images.head/chunk-000/file-000.mp4").is_file()
    assert "observation.images.head" not in pq.read_table(root / "data/chunk-000/file-000.parquet").column_names
    rows = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert rows[1]["videos/observation.images.head/from_timestamp"] == pytest.approx(0.5)
    assert rows[1]["videos/observation.images.head/to_timestamp"] == pytest.approx(1.2)
    back = read_lerobot(root)
    for a, b in zip(eps, back):
        np.testing.assert_array_equal(a["action"], b["action"])
        got = b["observation.images.head"]
        assert got.shape == a["observation.images.head"].shape and got.dtype == np.uint8
        assert np.abs(got.astype(int) - a["observation.images.head"]).max() <= 3  # lossy, but close


def test_lerobot_reads_video_written_by_another_program(tmp_path):
    import imageio_ffmpeg

    lengths = (4, 6)
    path = tmp_path / "videos/observation.images.cam/chunk-000/file-000.mp4"
    path.parent.mkdir(parents=True)
    gen = imageio_ffmpeg.write_frames(
        str(path),
        (24, 16),
        fps=10,
        codec="libx264",
        pix_fmt_out="yuv420p",
        quality=9,
        macro_block_size=1,
        ffmpeg_log_level="error",
    )
    gen.send(None)
    for f in _smooth_frames(sum(lengths)):
        gen.send(f)
    gen.close()
    tables, rows, start = [], [], 0
    for e, T in enumerate(lengths):
        tables.append(
            pa.table(
                {
                    "observation.state": pa.array(np.arange(T, dtype=np.float32)),
                    "frame_index": pa.array(np.arange(T, dtype=np.int64)),
                    "episode_index": pa.array(np.full(T, e, dtype=np.int64)),
                    "index": pa.array(np.arange(start, start + T, dtype=np.int64)),
                    "task_index": pa.array(np.zeros(T, dtype=np.int64)),
                    "timestamp": pa.array(np.arange(T, dtype=np.float32) / 10),
                }
            )
        )
        rows.append(
            {
                "episode_index": e,
                "tasks": ["look"],
                "length": T,
                "data/chunk_index": 0,
                "data/file_index": 0,
                "dataset_from_index": start,
                "dataset_to_index": start + T,
                "videos/observation.images.cam/chunk_index": 0,
                "videos/observation.images.cam/file_index": 0,
                "videos/observation.images.cam/from_timestamp": start / 10,
                "videos/observation.images.cam/to_timestamp": (start + T) / 10,
            }
        )
        start += T
    (tmp_path / "data/chunk-000").mkdir(parents=True)
    pq.write_table(pa.concat_tables(tables), tmp_path / "data/chunk-000/file-000.parquet")
    (tmp_path / "meta/episodes/chunk-000").mkdir(parents=True)
    pq.write_table(pa.Table.from_pylist(rows), tmp_path / "meta/episodes/chunk-000/file-000.parquet")
    pq.write_table(pa.table({"task": ["look"], "task_index": [0]}), tmp_path / "meta/tasks.parquet")
    scalar = {"dtype": "int64", "shape": [1], "names": None}
    info = {
        "codebase_version": "v3.0", "fps": 10, "total_episodes": 2, "total_frames": start,
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4",
        "features": {
            "observation.images.cam": {"dtype": "video", "shape": [16, 24, 3], "names": ["height", "width", "channel"]},
            "observation.state": {"dtype": "float32", "shape": [1], "names": None},
            "timestamp": {"dtype": "float32", "shape": [1], "names": None},
            "frame_index": scalar, "episode_index": scalar, "index": scalar, "task_index": scalar,
        },
    }  # fmt: skip
    (tmp_path / "meta/info.json").write_text(json.dumps(info))
    eps = read_lerobot(tmp_path)
    assert [len(e) for e in eps] == [4, 6]
    # episode 1 starts at frame 4 of the shared file
    np.testing.assert_allclose(eps[1]["observation.images.cam"][:, 8, 12, 0], 12 * np.arange(4, 10) + 20, atol=3)


def test_lerobot_reads_nested_and_length_one_lists_and_rejects_wrong_shapes(tmp_path):
    root = tmp_path / "ds"
    _write_foreign_lerobot(root, _progress_states(np.random.default_rng(0), (5, 6, 7)))
    # rewrite file-000 with a 2-D feature stored as nested lists and a shape-(1,) feature as 1-long lists
    path = root / "data/chunk-000/file-000.parquet"
    t = pq.read_table(path)
    n = t.num_rows
    grid = np.arange(n * 6, dtype=np.float64).reshape(n, 2, 3)
    t = t.append_column("observation.grid", pa.array(grid.tolist(), pa.list_(pa.list_(pa.float64(), 3), 2)))
    t = t.append_column("observation.gripper", pa.array([[float(i)] for i in range(n)], pa.list_(pa.float64())))
    pq.write_table(t, path)
    info = json.loads((root / "meta/info.json").read_text())
    info["features"]["observation.grid"] = {"dtype": "float64", "shape": [2, 3], "names": None}
    info["features"]["observation.gripper"] = {"dtype": "float64", "shape": [1], "names": None}
    (root / "meta/info.json").write_text(json.dumps(info))
    t2 = pq.read_table(root / "data/chunk-000/file-001.parquet")
    t2 = t2.append_column("observation.grid", pa.array(np.zeros((7, 2, 3)).tolist(), pa.list_(pa.list_(pa.float64()))))
    t2 = t2.append_column("observation.gripper", pa.array(np.zeros(7)))
    pq.write_table(t2, root / "data/chunk-000/file-001.parquet")
    eps = read_lerobot(root)
    np.testing.assert_array_equal(eps[1]["observation.grid"], grid[5:11])
    assert eps[1]["observation.gripper"].tolist() == [5.0, 6, 7, 8, 9, 10]
    info["features"]["observation.grid"]["shape"] = [3, 3]
    (root / "meta/info.json").write_text(json.dumps(info))
    with pytest.raises(InvalidInputError, match=r"episode 0, field 'observation.grid': 30 values for 5 frames"):
        read_lerobot(root)


def test_lerobot_image_stats_equal_numpy_on_the_pixels():
    from skillweave.data.lerobot import QUANTILES, _feature_stats

    x = np.random.default_rng(3).integers(0, 256, (7, 5, 9, 3), dtype=np.uint8)
    x[..., 2] //= 4  # a channel that does not span 0..255
    got = _feature_stats(x, image=True)
    flat = x.reshape(-1, 3).astype(np.float64) / 255
    want = {"min": flat.min(0), "max": flat.max(0), "mean": flat.mean(0), "std": flat.std(0)}
    want |= {k: np.quantile(flat, q, axis=0) for k, q in QUANTILES.items()}
    for k, v in want.items():
        np.testing.assert_allclose(got[k].ravel(), v, rtol=1e-12, atol=1e-12, err_msg=k)
    assert got["mean"].shape == (3, 1, 1) and got["count"].tolist() == [7]


def test_lerobot_export_is_byte_reproducible_whatever_the_feature_order(tmp_path):
    eps = _own_episodes(np.random.default_rng(5))
    shuffled = [Episode(dict(reversed(list(e.features.items()))), e.metadata) for e in eps]
    a, b = write_lerobot(eps, tmp_path / "a"), write_lerobot(shuffled, tmp_path / "b")
    for rel in ("meta/info.json", "meta/stats.json", "data/chunk-000/file-000.parquet", "meta/tasks.parquet",
                "meta/episodes/chunk-000/file-000.parquet"):  # fmt: skip
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel
