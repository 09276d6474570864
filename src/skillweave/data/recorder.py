"""Crash-safe episode datasets: one safetensors file per finished episode plus an append-only JSON index.

Layout of a dataset folder::

    episode_000000.safetensors   features of one episode (+ its metadata as JSON in the header)
    index.jsonl                  one line per durable episode: {"file", "length", "keys", "metadata"}

An episode is buffered in memory while it is recorded. :meth:`EpisodeRecorder.finish` writes it to a
temporary file, fsyncs and atomically renames it, and only then appends (and fsyncs) its index line. A
crash mid-episode therefore leaves earlier episodes untouched; at worst an orphan file without an index
line (or a torn last index line) remains, which the loader reports and skips.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from safetensors import SafetensorError
from safetensors.numpy import load_file, save_file

from skillweave.core.episode import Episode, check_episodes
from skillweave.core.validation import InvalidInputError

INDEX_FILE = "index.jsonl"


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class EpisodeRecorder:
    """Record episodes frame by frame into a dataset folder.

    Use ``start()``, ``add(frame)`` per step and ``finish()``; or ``with recorder.episode(meta) as ep:``
    which discards the episode if the block raises. ``write(episode)`` stores a ready :class:`Episode`.

    Args:
        root: dataset folder (created if missing; existing episodes are kept and appended to).
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        for tmp in self.root.glob("*.tmp"):  # leftovers of a crash during a write
            tmp.unlink()
        self._next = self._next_index()
        self._frames: list[dict[str, np.ndarray]] | None = None
        self._meta: dict[str, Any] = {}

    def _next_index(self) -> int:
        used = [int(p.stem.split("_")[1]) for p in self.root.glob("episode_*.safetensors")]
        return max(used, default=-1) + 1

    @property
    def recording(self) -> bool:
        return self._frames is not None

    def start(self, metadata: Mapping[str, Any] | None = None) -> None:
        """Begin a new episode (a still-open one is discarded)."""
        self._frames, self._meta = [], dict(metadata or {})

    def add(self, frame: Mapping[str, Any]) -> None:
        """Append one frame: feature key → array (per-frame shape)."""
        if self._frames is None:
            raise RuntimeError("call start() before add()")
        self._frames.append({k: np.asarray(v) for k, v in frame.items()})

    def discard(self) -> None:
        """Drop the episode being recorded."""
        self._frames = None

    def finish(self, **metadata: Any) -> Path:
        """Validate and durably store the current episode; returns its file."""
        if not self._frames:
            raise InvalidInputError("cannot finish an episode with no frames")
        keys = list(self._frames[0])
        for t, f in enumerate(self._frames):
            if list(f) != keys:
                raise InvalidInputError(f"frame {t} has keys {sorted(f)}, frame 0 has {sorted(keys)}")
        ep = Episode({k: np.stack([f[k] for f in self._frames]) for k in keys}, {**self._meta, **metadata})
        self._frames = None
        return self.write(ep)

    def write(self, episode: Episode) -> Path:
        """Durably store a complete episode (atomic file, then index line)."""
        episode.validate()
        name = f"episode_{self._next:06d}.safetensors"
        path, tmp = self.root / name, self.root / (name + ".tmp")
        meta_json = json.dumps(episode.metadata)
        save_file(
            {k: np.ascontiguousarray(v) for k, v in episode.features.items()},
            str(tmp),
            metadata={"skillweave.metadata": meta_json},
        )
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
        _fsync_dir(self.root)
        line = json.dumps(
            {"file": name, "length": len(episode), "keys": sorted(episode.features), "metadata": episode.metadata}
        )
        with open(self.root / INDEX_FILE, "a") as f:
            f.write(line + "\n")
            f.flush()
            os.fsync(f.fileno())
        self._next += 1
        return path

    def episode(self, metadata: Mapping[str, Any] | None = None) -> _EpisodeContext:
        """Context manager: finish on normal exit, discard if the block raises."""
        return _EpisodeContext(self, metadata)


class _EpisodeContext:
    def __init__(self, rec: EpisodeRecorder, metadata: Mapping[str, Any] | None) -> None:
        self.rec, self.metadata = rec, metadata

    def __enter__(self) -> EpisodeRecorder:
        self.rec.start(self.metadata)
        return self.rec

    def __exit__(self, exc_type: Any, *_: Any) -> None:
        if exc_type is None:
            self.rec.finish()
        else:
            self.rec.discard()


@dataclass
class DatasetReport:
    """What :func:`load_episodes` found besides the episodes: skipped partial writes, with reasons."""

    n_episodes: int = 0
    skipped: list[str] = field(default_factory=list)


def load_episodes(root: str | Path, keys: Sequence[str] = (), report: DatasetReport | None = None) -> list[Episode]:
    """Load and validate every indexed episode of a dataset folder.

    Orphan files (no index line: a crash between the file and its index line) and a torn last index
    line are skipped and listed in ``report.skipped``. An indexed file that is missing or unreadable
    is an error.

    Args:
        root: dataset folder written by :class:`EpisodeRecorder`.
        keys: features every episode must have (checked with ``check_episodes``).
        report: filled with counts and skipped entries when given.
    """
    root = Path(root)
    report = report if report is not None else DatasetReport()
    index = root / INDEX_FILE
    if not root.is_dir():
        raise InvalidInputError(f"dataset folder {root} does not exist")
    lines = index.read_text().splitlines() if index.is_file() else []
    entries = []
    for i, line in enumerate(lines):
        try:
            entries.append(json.loads(line))
        except json.JSONDecodeError as e:
            if i == len(lines) - 1:
                report.skipped.append(f"{INDEX_FILE} line {i + 1}: torn last line (crash while indexing)")
                continue
            raise InvalidInputError(f"{index} line {i + 1} is not valid JSON: {e}") from e
    indexed = {e["file"] for e in entries}
    for p in sorted(root.glob("episode_*.safetensors")):
        if p.name not in indexed:
            report.skipped.append(f"{p.name}: not in the index (partial episode from a crash); ignored")
    episodes = []
    for e in entries:
        path = root / e["file"]
        if not path.is_file():
            raise InvalidInputError(f"{index} lists {e['file']}, which is missing")
        try:
            arrays = load_file(str(path))
        except (SafetensorError, OSError) as err:
            raise InvalidInputError(f"episode file {path} is unreadable: {err}") from err
        ep = Episode(arrays, dict(e.get("metadata", {})))
        if len(ep) != e["length"]:
            raise InvalidInputError(f"{path} has {len(ep)} frames but the index says {e['length']}")
        episodes.append(ep)
    if keys or episodes:
        check_episodes(episodes, keys)
    report.n_episodes = len(episodes)
    return episodes


def save_episodes(root: str | Path, episodes: Iterable[Episode]) -> Path:
    """Store episodes with an :class:`EpisodeRecorder`; returns the folder."""
    rec = EpisodeRecorder(root)
    for ep in episodes:
        rec.write(ep)
    return rec.root
