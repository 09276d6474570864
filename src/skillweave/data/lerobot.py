"""LeRobotDataset v3.0 read and write with pyarrow (the ``lerobot`` package needs NumPy 2 and torch < 2.12).

Layout and field names follow huggingface/lerobot (commit 7427f31): ``src/lerobot/datasets/utils.py``
(path templates, ``DatasetInfo`` fields, default chunk/file sizes), ``feature_utils.py``
(``get_hf_features_from_features``: shape (1,) -> scalar ``Value``, 1-D -> fixed-length ``List``, ``image``
-> ``Image``), ``io_utils.py`` (``write_info``/``write_stats``/``write_tasks``: a pandas frame indexed by
``task`` with a ``task_index`` column), ``dataset_metadata.py``/``dataset_writer.py`` (episode rows:
``episode_index``, ``tasks``, ``length``, ``data/chunk_index``, ``data/file_index``, ``dataset_from_index``,
``dataset_to_index``, ``meta/episodes/chunk_index``, ``meta/episodes/file_index``, ``stats/<key>/<stat>``,
``videos/<key>/{chunk_index,file_index,from_timestamp,to_timestamp}``), ``compute_stats.py`` (min, max,
mean, std, count, q01..q99; image stats per channel in [0, 1], shape (C, 1, 1)), ``utils/constants.py``
(``DEFAULT_FEATURES``) and ``scripts/convert_dataset_v21_to_v30.py``::

    meta/info.json                                codebase_version "v3.0", fps, features, totals, templates
    meta/stats.json                               per-feature statistics over the whole dataset
    meta/tasks.parquet                            task (index) -> task_index
    meta/episodes/chunk-000/file-000.parquet      one row per episode (lengths, offsets, stats)
    data/chunk-000/file-000.parquet               one row per frame, episodes back to back
    videos/<key>/chunk-000/file-000.mp4           read only: ``video`` features decoded with imageio-ffmpeg

Images are written as the ``image`` feature: a struct {bytes: PNG, path: null}, as HF ``datasets.Image``
embeds them. The skill acting at each frame is a ``string`` feature ``skill`` (as is any feature with a
``<key>_names`` list in the episode metadata) and interventions a ``bool`` feature ``intervention``.
A column ``skillweave/episode`` in the episode rows (JSON: the episode's metadata and per-frame shapes)
makes own -> LeRobot -> own exact; datasets from other writers lack it.
"""

from __future__ import annotations

import io
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from skillweave.core.episode import IMAGE_PREFIX, Episode
from skillweave.core.optional import require
from skillweave.core.validation import InvalidInputError
from skillweave.data.schema import (
    check_consistent,
    code_labels,
    label_codes,
    label_features,
    make_episode,
    names_key,
    progress,
)
from skillweave.data.video import VideoWriter, read_video

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000
DATA_FILES_SIZE_IN_MB = 100
VIDEO_FILES_SIZE_IN_MB = 200
CHUNK_FILE = "chunk-{chunk_index:03d}/file-{file_index:03d}"
DATA_PATH = "data/" + CHUNK_FILE + ".parquet"
VIDEO_PATH = "videos/{video_key}/" + CHUNK_FILE + ".mp4"
EPISODES_PATH = "meta/episodes/" + CHUNK_FILE + ".parquet"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
DEFAULT_FEATURES: dict[str, dict[str, Any]] = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}
# imageio-ffmpeg quality 9 is x264 CRF 5: near-lossless, still the plain High profile every player decodes.
VIDEO_QUALITY = 9
QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}
EPISODE_COLUMN = "skillweave/episode"
DEFAULT_TASK = "unspecified task"


def _pa() -> tuple[Any, Any]:
    pa = require("pyarrow", "data", "LeRobot datasets")
    return pa, require("pyarrow.parquet", "data", "LeRobot datasets")


# -- writing ------------------------------------------------------------------------------------------
def _feature_spec(
    key: str, dtype: np.dtype, shape: tuple[int, ...], labels: bool, video: bool, fps: int
) -> dict[str, Any]:
    if key in DEFAULT_FEATURES:
        raise InvalidInputError(f"feature {key!r} is reserved by LeRobot (it writes {sorted(DEFAULT_FEATURES)})")
    if labels:
        return {"dtype": "string", "shape": [1], "names": None}
    if key.startswith(IMAGE_PREFIX) and video:
        h, w, c = shape
        if c != 3 or h % 2 or w % 2:
            raise InvalidInputError(
                f"video feature {key!r} needs even-sized RGB frames, got {shape}; write it as images"
            )
        info = {
            "video.height": h, "video.width": w, "video.codec": "h264", "video.pix_fmt": "yuv420p",
            "video.is_depth_map": False, "video.fps": fps, "video.channels": c, "has_audio": False,
        }
        return {"dtype": "video", "shape": list(shape), "names": ["height", "width", "channels"], "info": info}
    if key.startswith(IMAGE_PREFIX):
        return {"dtype": "image", "shape": list(shape), "names": ["height", "width", "channels"]}
    if len(shape) > 1:
        raise InvalidInputError(
            f"feature {key!r} has per-frame shape {shape}; LeRobot export stores scalars, vectors and "
            f"{IMAGE_PREFIX}<camera> images"
        )
    return {"dtype": dtype.name, "shape": list(shape) or [1], "names": None}


def _hf_feature(spec: dict[str, Any]) -> dict[str, Any]:
    """The ``datasets`` (>= 4) feature JSON of a LeRobot feature, stored in the parquet schema metadata."""
    if spec["dtype"] == "image":
        return {"_type": "Image"}
    value = {"dtype": spec["dtype"], "_type": "Value"}
    return value if spec["shape"] == [1] else {"feature": value, "length": spec["shape"][0], "_type": "List"}


def _png(frame: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(frame[..., 0] if frame.shape[-1] == 1 else frame).save(buf, format="PNG")
    return buf.getvalue()


def _column(pa: Any, spec: dict[str, Any], values: Any) -> Any:
    if spec["dtype"] == "image":
        pngs = [_png(f) for f in values]
        return pa.StructArray.from_arrays(
            [pa.array(pngs, pa.binary()), pa.array([None] * len(pngs), pa.string())], names=["bytes", "path"]
        )
    if spec["dtype"] == "string":
        return pa.array(values, pa.string())
    arr = np.ascontiguousarray(values)
    if spec["shape"] == [1]:
        return pa.array(arr.reshape(len(arr)))
    return pa.FixedSizeListArray.from_arrays(pa.array(arr.reshape(-1)), spec["shape"][0])


def _uint8_image_stats(x: np.ndarray) -> dict[str, np.ndarray]:
    """Per-channel min, max, mean, std and quantiles of uint8 pixels from 256-bin histograms, equal to
    NumPy's (linear-interpolation quantiles) on the flattened pixels but without sorting millions of them.

    Args:
        x: uint8 (T, H, W, C).
    Returns:
        each statistic as (C,), in pixel units.
    """
    flat = x.reshape(-1, x.shape[-1])
    n = len(flat)
    levels = np.arange(256, dtype=np.float64)
    hist = np.stack([np.bincount(flat[:, c], minlength=256) for c in range(flat.shape[1])]).astype(np.float64)
    mean = hist @ levels / n
    out = {
        "min": np.array([np.flatnonzero(h)[0] for h in hist], np.float64),
        "max": np.array([np.flatnonzero(h)[-1] for h in hist], np.float64),
        "mean": mean,
        "std": np.sqrt(np.maximum((hist * (levels[None] - mean[:, None]) ** 2).sum(1) / n, 0.0)),
    }
    cum = np.cumsum(hist, axis=1)
    for key, q in QUANTILES.items():
        pos = q * (n - 1)
        lo, frac = int(np.floor(pos)), pos - np.floor(pos)
        # the k-th smallest pixel (0-based) is the first level whose cumulative count exceeds k
        v_lo = np.array([np.searchsorted(c, lo, side="right") for c in cum], np.float64)
        v_hi = np.array([np.searchsorted(c, min(lo + 1, n - 1), side="right") for c in cum], np.float64)
        out[key] = v_lo + frac * (v_hi - v_lo)
    return out


def _feature_stats(x: np.ndarray, image: bool) -> dict[str, np.ndarray]:
    """LeRobot's per-feature statistics of one episode: (C, 1, 1) per channel in [0, 1] for images."""
    if image:
        out = {k: v / 255.0 for k, v in _uint8_image_stats(x).items()}
        shape: tuple[int, ...] = (x.shape[-1], 1, 1)
    else:
        flat = x.reshape(len(x), -1).astype(np.float64)
        shape = x.shape[1:] or (1,)
        qs = np.quantile(flat, list(QUANTILES.values()), axis=0)  # one call: most of the export's time
        out = {
            "min": flat.min(0),
            "max": flat.max(0),
            "mean": flat.mean(0),
            "std": flat.std(0),
            **dict(zip(QUANTILES, qs)),
        }
    stats = {k: v.reshape(shape) for k, v in out.items()}
    stats["count"] = np.array([len(x)])
    return stats


def _aggregate(stats: Sequence[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Dataset statistics from episode statistics, pooled as LeRobot's ``aggregate_stats`` does."""
    n = np.array([s["count"][0] for s in stats], dtype=np.float64)
    w = n.reshape(-1, *([1] * stats[0]["mean"].ndim)) / n.sum()
    means = np.stack([s["mean"] for s in stats])
    mean = (w * means).sum(0)
    var = (w * (np.stack([s["std"] for s in stats]) ** 2 + (means - mean) ** 2)).sum(0)
    out = {
        "min": np.min([s["min"] for s in stats], axis=0),
        "max": np.max([s["max"] for s in stats], axis=0),
        "mean": mean,
        "std": np.sqrt(var),
        **{k: (w * np.stack([s[k] for s in stats])).sum(0) for k in QUANTILES},
    }
    out["count"] = np.array([int(n.sum())])
    return out


def _write_json(path: Path, obj: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=4) + "\n")


def _write_tasks(pa: Any, pq: Any, root: Path, tasks: list[str]) -> None:
    # pandas metadata marks `task` as the index, so `pd.read_parquet` gives LeRobot's frame (index task).
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [],
        "columns": [
            {
                "name": "task_index",
                "field_name": "task_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": None},
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }
    table = pa.table(
        {"task_index": pa.array(range(len(tasks)), pa.int64()), "task": pa.array(tasks, pa.string())}
    ).replace_schema_metadata({"pandas": json.dumps(pandas_meta)})
    pq.write_table(table, root / TASKS_PATH)


def write_lerobot(
    episodes: Sequence[Episode],
    root: str | Path,
    fps: int = 10,
    robot_type: str | None = None,
    video: bool = False,
    progress_bar: bool = False,
) -> Path:
    """Write episodes as a LeRobotDataset v3.0 folder (images as PNG ``image`` features, or MP4 videos).

    Args:
        episodes: one schema throughout; features (T,) / (T, d) of a numeric or bool dtype,
            ``observation.images.<cam>`` uint8 (T, H, W, C), and optional ``skill`` codes.
        root: dataset folder; must not contain a dataset already.
        fps: frame rate written to ``info.json`` (``timestamp`` = frame_index / fps).
        robot_type: ``info.json``'s ``robot_type``.
        video: store cameras as ``video`` features (H.264, one MP4 per camera, episodes back to back)
            instead of lossless PNG ``image`` features; smaller, but reading them back is lossy.
    """
    pa, pq = _pa()
    root = Path(root)
    if (root / INFO_PATH).exists():
        raise InvalidInputError(f"{root} already holds a LeRobot dataset ({INFO_PATH}); choose an empty folder")
    if int(fps) <= 0:
        raise InvalidInputError(f"fps must be positive, got {fps}")
    ref = check_consistent(episodes, "LeRobot")
    strings = set(label_features(episodes[0]))
    specs = {k: _feature_spec(k, dtype, shape, k in strings, video, int(fps)) for k, (dtype, shape) in ref.items()}
    features = {**specs, **DEFAULT_FEATURES}
    videos = [k for k, s in specs.items() if s["dtype"] == "video"]
    hf = {k: _hf_feature(s) for k, s in features.items() if k not in videos}
    schema = pa.schema(
        [
            pa.field(k, _column(pa, s, ["x"] if k in strings else episodes[0].features[k][:1]).type)
            for k, s in specs.items()
            if k not in videos
        ]
        + [pa.field(k, pa.from_numpy_dtype(np.dtype(s["dtype"]))) for k, s in DEFAULT_FEATURES.items()],
        metadata={"huggingface": json.dumps({"info": {"features": hf}})},
    )
    tasks: list[str] = []
    rows: list[dict[str, Any]] = []
    ep_stats: list[dict[str, dict[str, np.ndarray]]] = []
    file_index, file_bytes, writer, frame0 = 0, 0, None, 0
    video_writers = {
        k: VideoWriter(root / _format(VIDEO_PATH, 0, video_key=k), fps, VIDEO_QUALITY, pad=False) for k in videos
    }
    try:
        for i, ep in enumerate(progress(episodes, len(episodes), "LeRobot export", progress_bar)):
            T = len(ep)
            task = ep.metadata.get("task", DEFAULT_TASK)
            task = task if isinstance(task, str) else str(task)
            if task not in tasks:
                tasks.append(task)
            cols = {k: code_labels(ep, k, f"episode {i}") if k in strings else ep.features[k] for k in specs}
            cols["timestamp"] = np.arange(T, dtype=np.float32) / np.float32(fps)
            cols["frame_index"] = np.arange(T, dtype=np.int64)
            cols["episode_index"] = np.full(T, i, dtype=np.int64)
            cols["index"] = np.arange(frame0, frame0 + T, dtype=np.int64)
            cols["task_index"] = np.full(T, tasks.index(task), dtype=np.int64)
            table = pa.Table.from_arrays([_column(pa, features[k], cols[k]) for k in schema.names], schema=schema)
            if writer is not None and file_bytes + table.nbytes > DATA_FILES_SIZE_IN_MB * 2**20:
                writer.close()
                writer, file_index, file_bytes = None, file_index + 1, 0
            if writer is None:
                path = root / _format(DATA_PATH, file_index)
                path.parent.mkdir(parents=True, exist_ok=True)
                writer = pq.ParquetWriter(path, schema, compression="snappy", use_dictionary=True)
            writer.write_table(table)
            file_bytes += table.nbytes
            for k, vw in video_writers.items():
                vw.append(ep.features[k])
            stats = {
                k: _feature_stats(np.asarray(cols[k]), specs.get(k, {}).get("dtype") in ("image", "video"))
                for k in features
                if features[k]["dtype"] != "string"
            }
            ep_stats.append(stats)
            chunk, fidx = divmod(file_index, CHUNKS_SIZE)
            rows.append(
                {
                    "episode_index": i,
                    "tasks": [task],
                    "length": T,
                    "data/chunk_index": chunk,
                    "data/file_index": fidx,
                    "dataset_from_index": frame0,
                    "dataset_to_index": frame0 + T,
                    **{f"stats/{k}/{s}": v.tolist() for k, st in stats.items() for s, v in st.items()},
                    **{
                        f"videos/{k}/{field}": value
                        for k in videos
                        for field, value in (
                            ("chunk_index", 0),
                            ("file_index", 0),
                            ("from_timestamp", frame0 / fps),
                            ("to_timestamp", (frame0 + T) / fps),
                        )
                    },
                    "meta/episodes/chunk_index": 0,
                    "meta/episodes/file_index": 0,
                    EPISODE_COLUMN: json.dumps(
                        {
                            "metadata": ep.metadata,
                            "frame_shapes": {k: list(ep.features[k].shape[1:]) for k in sorted(ep.features)},
                        }
                    ),
                }
            )
            frame0 += T
    finally:
        if writer is not None:
            writer.close()
        for vw in video_writers.values():
            vw.close()
    pq.write_table(pa.Table.from_pylist(rows), _mkparent(root / _format(EPISODES_PATH, 0)))
    _write_tasks(pa, pq, root, tasks)
    stats_all = {k: _aggregate([s[k] for s in ep_stats]) for k in ep_stats[0]}
    _write_json(root / STATS_PATH, {k: {s: v.tolist() for s, v in st.items()} for k, st in stats_all.items()})
    info = {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": robot_type,
        "total_episodes": len(episodes),
        "total_frames": frame0,
        "total_tasks": len(tasks),
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": DATA_FILES_SIZE_IN_MB,
        "video_files_size_in_mb": VIDEO_FILES_SIZE_IN_MB,
        "fps": int(fps),
        "splits": {"train": f"0:{len(episodes)}"},
        "data_path": DATA_PATH,
        "video_path": VIDEO_PATH if videos else None,
        "features": features,
    }
    # info.json last: the reader starts from it, so an export that failed part-way is never read as whole.
    _write_json(root / INFO_PATH, info)
    return root


def _format(template: str, file_index: int, **kw: Any) -> str:
    chunk, fidx = divmod(file_index, CHUNKS_SIZE)
    return template.format(chunk_index=chunk, file_index=fidx, **kw)


def _mkparent(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


# -- reading ------------------------------------------------------------------------------------------
def read_info(root: str | Path) -> dict[str, Any]:
    """``meta/info.json`` of a v3 dataset, checked for the fields the reader needs."""
    path = Path(root) / INFO_PATH
    if not path.is_file():
        raise InvalidInputError(f"{root} is not a LeRobot dataset: {INFO_PATH} is missing")
    try:
        info = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise InvalidInputError(f"{path} is not valid JSON: {e}") from e
    version = str(info.get("codebase_version", ""))
    if not version.startswith("v3."):
        raise InvalidInputError(
            f"{path}: codebase_version is {version or 'missing'!r}; only v3.x is read "
            "(convert v2.1 with lerobot.scripts.convert_dataset_v21_to_v30)"
        )
    for field in ("fps", "features", "data_path"):
        if field not in info:
            raise InvalidInputError(f"{path} lacks the field {field!r}")
    for key, ft in info["features"].items():
        if not isinstance(ft, dict) or "dtype" not in ft or not isinstance(ft.get("shape"), list):
            raise InvalidInputError(f"{path}: features[{key!r}] needs 'dtype' and a 'shape' list, got {ft!r}")
    return info


def _to_numpy(pa: Any, col: Any, ft: dict[str, Any], where: str) -> np.ndarray | list[str]:
    col = col.combine_chunks() if hasattr(col, "combine_chunks") else col
    if col.null_count:
        raise InvalidInputError(f"{where}: {col.null_count} missing (null) value(s)")
    dtype, shape = ft["dtype"], tuple(ft["shape"])
    if dtype == "string":
        return col.to_pylist()
    if dtype == "image":
        from PIL import Image

        if not pa.types.is_struct(col.type) or col.type.get_field_index("bytes") < 0:
            raise InvalidInputError(f"{where}: an image column must be a struct with 'bytes', got {col.type}")
        frames = []
        for b in col.field("bytes").to_pylist():
            if b is None:
                raise InvalidInputError(f"{where}: a frame has no image bytes (path-only images are not read)")
            img = np.asarray(Image.open(io.BytesIO(b)).convert("L" if shape[-1] == 1 else "RGB"))
            frames.append(img[..., None] if img.ndim == 2 else img)
        out = np.stack(frames)
        if out.shape[1:] != shape:
            raise InvalidInputError(f"{where}: images are {out.shape[1:]}, info.json says shape {list(shape)}")
    else:
        # Value (shape (1,)), fixed or variable-length List (1-D), nested lists (ArrayND storage): peel
        # the list levels, then check that the values fill (T, *shape) exactly.
        values = col
        while any(f(values.type) for f in (pa.types.is_list, pa.types.is_fixed_size_list, pa.types.is_large_list)):
            lengths = values.value_lengths().to_numpy(zero_copy_only=False)
            if len(lengths) and (lengths != lengths[0]).any():
                raise InvalidInputError(f"{where}: ragged rows (lengths {sorted(set(lengths.tolist()))})")
            values = values.flatten()
        if values.null_count:
            raise InvalidInputError(f"{where}: {values.null_count} missing (null) value(s)")
        frame = () if shape == (1,) else shape
        if len(values) != len(col) * int(np.prod(frame)):
            raise InvalidInputError(
                f"{where}: {len(values)} values for {len(col)} frames, but info.json says shape {list(shape)}"
            )
        out = values.to_numpy(zero_copy_only=False).reshape(len(col), *frame)
    return out if dtype == "image" else out.astype(np.dtype(dtype), copy=False)


def read_lerobot(root: str | Path, progress_bar: bool = False) -> list[Episode]:
    """Load every episode of a LeRobotDataset v3 folder, validated against ``meta/info.json``.

    Feature shapes (1,) give (T,) arrays; ``string`` features (``skill``, a language instruction, ...)
    become integer codes with ``metadata['<key>_names']``; ``video`` features are decoded from their MP4
    files. Errors name the file, the episode and the field: a missing column, rows that do not add up to
    the episode's ``length``, frame indices that do not run 0..T-1, NaNs, shapes that disagree with
    ``info.json``.
    """
    pa, pq = _pa()
    root = Path(root)
    info = read_info(root)
    features: dict[str, dict[str, Any]] = info["features"]
    fps = float(info["fps"])
    tasks = _read_tasks(pq, root)
    ep_files = sorted((root / "meta" / "episodes").glob("chunk-*/file-*.parquet"))
    if not ep_files:
        raise InvalidInputError(f"{root}: no episode metadata under meta/episodes/chunk-*/file-*.parquet")
    rows = [r for f in ep_files for r in pq.read_table(f).to_pylist()]
    for need in ("episode_index", "length", "data/chunk_index", "data/file_index"):
        if any(need not in r for r in rows):
            raise InvalidInputError(f"{root}: the episode rows in meta/episodes lack the column {need!r}")
    rows.sort(key=lambda r: r["episode_index"])
    if "total_episodes" in info and info["total_episodes"] != len(rows):
        raise InvalidInputError(
            f"{root}: info.json says {info['total_episodes']} episodes, meta/episodes has {len(rows)}"
        )
    own = [k for k, ft in features.items() if k not in DEFAULT_FEATURES]
    tables: dict[Path, tuple[Any, dict[int, np.ndarray]]] = {}
    videos: dict[Path, np.ndarray] = {}
    episodes = []
    for row in progress(rows, len(rows), "LeRobot import", progress_bar):
        e = row["episode_index"]
        where = f"{root} episode {e}"
        path = root / info["data_path"].format(chunk_index=row["data/chunk_index"], file_index=row["data/file_index"])
        if path not in tables:
            tables[path] = _read_data_file(pq, path, own, features, where, root)
        table, rows_of = tables[path]
        sel = rows_of.get(e, np.zeros(0, np.int64))
        T = int(row["length"])
        if len(sel) != T:
            raise InvalidInputError(f"{where}: {len(sel)} rows in {path.relative_to(root)}, but its length is {T}")
        contiguous = T > 0 and sel[-1] - sel[0] == T - 1
        part = table.slice(int(sel[0]), T) if contiguous else table.take(pa.array(sel))
        if "frame_index" in part.column_names:
            fi = part.column("frame_index").to_numpy(zero_copy_only=False)
            if not np.array_equal(fi, np.arange(T)):
                raise InvalidInputError(f"{where}: frame_index does not run 0..{T - 1} (episode boundary broken)")
        if "index" in part.column_names and "dataset_from_index" in row:
            idx = part.column("index").to_numpy(zero_copy_only=False)
            if not np.array_equal(idx, np.arange(row["dataset_from_index"], row["dataset_from_index"] + T)):
                raise InvalidInputError(f"{where}: index does not run dataset_from_index..dataset_to_index")
        extra = json.loads(row[EPISODE_COLUMN]) if row.get(EPISODE_COLUMN) else {}
        meta: dict[str, Any] = dict(extra.get("metadata", {}))
        if not extra:
            meta["episode_index"] = e
            if row.get("tasks"):
                meta["task"] = row["tasks"][0]
            elif "task_index" in part.column_names:
                meta["task"] = tasks.get(int(part.column("task_index")[0].as_py()), DEFAULT_TASK)
        arrays: dict[str, Any] = {}
        for k in own:
            ft = features[k]
            if ft["dtype"] == "video":
                arrays[k] = _video_frames(info, root, row, k, fps, T, videos, where)
                continue
            arrays[k] = _to_numpy(pa, part.column(k), ft, f"{where}, field {k!r}")
        for k in own:
            if features[k]["dtype"] == "string":
                nk = names_key(k)
                arrays[k], meta[nk] = label_codes(arrays[k], meta.get(nk), k, f"{where}, field {k!r}")
        for k, shape in extra.get("frame_shapes", {}).items():
            if k in arrays:
                arrays[k] = np.asarray(arrays[k]).reshape(T, *shape)
        episodes.append(make_episode(arrays, meta, where))
    return episodes


def _read_data_file(
    pq: Any, path: Path, own: Sequence[str], features: dict[str, dict[str, Any]], where: str, root: Path
) -> tuple[Any, dict[int, np.ndarray]]:
    """A data file's table and its row numbers per episode index (grouped once, not scanned per episode)."""
    if not path.is_file():
        raise InvalidInputError(f"{where}: its data file {path.relative_to(root)} is missing")
    # One chunk per column: the writer's row groups would otherwise make every per-episode slice walk them.
    table = pq.read_table(path).combine_chunks()
    need = ["episode_index", *(k for k in own if features[k]["dtype"] != "video")]
    missing = [k for k in need if k not in table.column_names]
    if missing:
        raise InvalidInputError(f"{where}: {path.relative_to(root)} lacks column(s) {missing} named in info.json")
    ep = table.column("episode_index").to_numpy(zero_copy_only=False)
    order = np.argsort(ep, kind="stable")
    keys, starts, counts = np.unique(ep[order], return_index=True, return_counts=True)
    return table, {int(k): order[a : a + n] for k, a, n in zip(keys, starts, counts)}


def _read_tasks(pq: Any, root: Path) -> dict[int, str]:
    path = root / TASKS_PATH
    if not path.is_file():
        return {}
    t = pq.read_table(path)
    name = "task" if "task" in t.column_names else "__index_level_0__"
    if name not in t.column_names or "task_index" not in t.column_names:
        raise InvalidInputError(f"{path} needs the columns 'task' and 'task_index', has {t.column_names}")
    return dict(zip(t.column("task_index").to_pylist(), t.column(name).to_pylist()))


def _video_frames(
    info: dict[str, Any],
    root: Path,
    row: dict[str, Any],
    key: str,
    fps: float,
    T: int,
    cache: dict[Path, np.ndarray],
    where: str,
) -> np.ndarray:
    if not info.get("video_path"):
        raise InvalidInputError(f"{where}: feature {key!r} is a video but info.json has no video_path")
    try:
        chunk, fidx = row[f"videos/{key}/chunk_index"], row[f"videos/{key}/file_index"]
        start = round(float(row[f"videos/{key}/from_timestamp"]) * fps)
    except KeyError as e:
        raise InvalidInputError(f"{where}: the episode row lacks {e.args[0]!r} for video {key!r}") from None
    path = root / info["video_path"].format(video_key=key, chunk_index=chunk, file_index=fidx)
    if path not in cache:
        if not path.is_file():
            raise InvalidInputError(f"{where}: video file {path.relative_to(root)} is missing")
        cache[path] = read_video(path)
    frames = cache[path][start : start + T]
    if len(frames) != T:
        raise InvalidInputError(
            f"{where}: {path.relative_to(root)} has {len(frames)} frames from {start}, episode needs {T}"
        )
    return frames
