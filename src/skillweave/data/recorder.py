"""Crash-safe episode datasets: one safetensors file per finished episode plus an append-only JSON index.

Layout of a dataset folder::

    episode_000000.safetensors   features of one episode (+ its metadata as JSON in the header)
    index.jsonl                  one line per durable episode: {"file", "length", "keys", "sha256", "metadata"}
    .lock                        flock(2) target: one writer at a time

An episode is buffered in memory while it is recorded. :meth:`EpisodeRecorder.finish` takes the folder
lock, writes the episode to a temporary file, fsyncs and atomically renames it, and only then appends
(and fsyncs) its index line. A kill -9 therefore leaves earlier episodes untouched; at worst a torn last
index line or a finished file without its index line remains. Opening a recorder repairs both (under the
lock): the torn line is cut off and a complete unindexed episode file gets its index line back, so a
finished episode is never lost. Because every write holds the lock, several recorders (threads or
processes) may append to one folder; each picks the next free file name under the lock.

:func:`load_episodes` verifies each episode against the sha256 in its index line, loads the good ones and
reports the bad ones (:class:`DatasetReport`, plus a warning); ``strict=True`` refuses a dataset with
any bad entry instead.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import re
import warnings
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from safetensors import SafetensorError
from safetensors.numpy import load as load_bytes
from safetensors.numpy import save_file

from skillweave.core.episode import Episode, check_episodes
from skillweave.core.files import file_sha256, write_atomic
from skillweave.core.validation import InvalidInputError

INDEX_FILE = "index.jsonl"
LOCK_FILE = ".lock"
_EPISODE_NAME = re.compile(r"episode_(\d{6,})\.safetensors")
_META_KEY = "skillweave.metadata"


@contextmanager
def _folder_lock(root: Path) -> Iterator[None]:
    """Exclusive flock on ``root/.lock``; the kernel drops it if the holder dies, so a kill -9 never
    leaves the folder locked."""
    fd = os.open(root / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing releases the lock


def _episode_files(root: Path) -> list[Path]:
    """Episode files with well-formed names; anything else in the folder is not ours and is left alone."""
    return sorted(p for p in root.glob("episode_*.safetensors") if _EPISODE_NAME.fullmatch(p.name) and p.is_file())


def _index_line(name: str, episode: Episode, sha256: str) -> str:
    return json.dumps(
        {
            "file": name,
            "length": len(episode),
            "keys": sorted(episode.features),
            "sha256": sha256,
            "metadata": episode.metadata,
        }
    )


def _append_line(index: Path, line: str) -> None:
    with open(index, "a") as f:
        f.write(line + "\n")
        f.flush()
        os.fsync(f.fileno())


class EpisodeRecorder:
    """Record episodes frame by frame into a dataset folder.

    Use ``start()``, ``add(frame)`` per step and ``finish()``; or ``with recorder.episode(meta) as ep:``
    which discards the episode if the block raises. ``write(episode)`` stores a ready :class:`Episode`.

    Opening repairs what a crash of an earlier writer left (see the module docstring); what was repaired
    is listed in :attr:`repairs`. Several recorders may append to one folder at once: every write holds
    the folder's lock.

    Args:
        root: dataset folder (created if missing; existing episodes are kept and appended to).
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        if self.root.exists() and not self.root.is_dir():
            raise InvalidInputError(f"dataset folder {self.root} is a file, not a folder")
        self.root.mkdir(parents=True, exist_ok=True)
        self.repairs: list[str] = []
        with _folder_lock(self.root):
            self._repair()
        self._frames: list[dict[str, np.ndarray]] | None = None
        self._meta: dict[str, Any] = {}

    # Callers hold the lock: whatever is half-written now belongs to a writer that died.
    def _repair(self) -> None:
        for tmp in self.root.glob("episode_*.safetensors*.tmp"):
            tmp.unlink()
            self.repairs.append(f"removed {tmp.name} (a write cut off by a crash)")
        index = self.root / INDEX_FILE
        data = index.read_bytes() if index.is_file() else b""
        end = data.rfind(b"\n") + 1
        if end < len(data):
            with open(index, "r+b") as f:
                f.truncate(end)
                os.fsync(f.fileno())
            self.repairs.append(f"{INDEX_FILE}: cut a torn last line of {len(data) - end} bytes")
        indexed = set()
        for line in data[:end].splitlines():
            try:
                indexed.add(json.loads(line)["file"])
            except (ValueError, KeyError, TypeError):
                continue  # a bad line is the loader's to report, not the recorder's to rewrite
        for path in _episode_files(self.root):
            if path.name in indexed:
                continue
            raw = path.read_bytes()
            try:
                ep = _decode(raw, path)
            except InvalidInputError as e:
                self.repairs.append(f"left {path.name} unindexed: {e}")
                continue
            _append_line(index, _index_line(path.name, ep, hashlib.sha256(raw).hexdigest()))
            self.repairs.append(f"re-indexed {path.name} (finished, but its index line was lost in a crash)")

    def _next_name(self) -> str:
        used = [int(m.group(1)) for p in _episode_files(self.root) if (m := _EPISODE_NAME.fullmatch(p.name))]
        return f"episode_{max(used, default=-1) + 1:06d}.safetensors"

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
        """Durably store a complete episode (atomic file, then index line with its sha256)."""
        episode.validate()
        meta_json = json.dumps(episode.metadata)
        tensors = {k: np.ascontiguousarray(v) for k, v in episode.features.items()}
        with _folder_lock(self.root):
            name = self._next_name()
            path = write_atomic(self.root / name,
                                lambda tmp: save_file(tensors, str(tmp), metadata={_META_KEY: meta_json}))
            digest = file_sha256(path)
            _append_line(self.root / INDEX_FILE, _index_line(name, episode, digest))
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
    """What :func:`load_episodes` found besides the good episodes.

    Attributes:
        n_episodes: episodes loaded.
        skipped: crash leftovers that are expected after a kill (a torn last index line, a finished file
            whose index line was lost); opening an :class:`EpisodeRecorder` repairs them.
        bad: indexed episodes that could not be trusted (missing, truncated, checksum mismatch, wrong
            length, a path outside the folder, a malformed index line), each with the reason.
        duplicates: index lines that repeat an earlier line's file; the first line is used.
        unverified: episodes indexed without a sha256 (written before checksums), loaded unchecked.
    """

    n_episodes: int = 0
    skipped: list[str] = field(default_factory=list)
    bad: list[str] = field(default_factory=list)
    duplicates: list[str] = field(default_factory=list)
    unverified: list[str] = field(default_factory=list)


def _decode(raw: bytes, path: Path) -> Episode:
    """Episode from a file's bytes (metadata from the header); InvalidInputError naming the file."""
    try:
        arrays = load_bytes(raw)
        header_len = int.from_bytes(raw[:8], "little")
        header = json.loads(raw[8 : 8 + header_len])
        meta = json.loads(header.get("__metadata__", {}).get(_META_KEY, "{}"))
    except (SafetensorError, ValueError, TypeError, AttributeError) as e:
        raise InvalidInputError(f"episode file {path} is unreadable (truncated or corrupt): {e}") from e
    try:
        return Episode(arrays, meta if isinstance(meta, dict) else {})
    except InvalidInputError as e:
        raise InvalidInputError(f"episode file {path}: {e}") from e


def _check_entry(e: Any, line_no: int) -> str:
    """The entry's file name, or InvalidInputError if the line is malformed or points outside the folder."""
    where = f"{INDEX_FILE} line {line_no}"
    if not isinstance(e, dict):
        raise InvalidInputError(f"{where}: expected a JSON object, got {type(e).__name__}")
    name = e.get("file")
    if not isinstance(name, str) or not name:
        raise InvalidInputError(f"{where}: field 'file' must be a file name, got {name!r}")
    # Index entries name files *in* the folder; a path could make a loader read anything on the machine.
    if Path(name).is_absolute() or Path(name).name != name or name in (".", ".."):
        raise InvalidInputError(f"{where}: field 'file' {name!r} points outside the dataset folder")
    length = e.get("length")
    if not isinstance(length, int) or isinstance(length, bool) or length < 1:
        raise InvalidInputError(f"{where}: field 'length' must be a positive integer, got {length!r}")
    if "sha256" in e and not (isinstance(e["sha256"], str) and re.fullmatch(r"[0-9a-f]{64}", e["sha256"])):
        raise InvalidInputError(f"{where}: field 'sha256' must be 64 hex digits, got {e['sha256']!r}")
    if not isinstance(e.get("metadata", {}), dict):
        raise InvalidInputError(f"{where}: field 'metadata' must be a JSON object")
    return name


def load_episodes(
    root: str | Path, keys: Sequence[str] = (), report: DatasetReport | None = None, strict: bool = False
) -> list[Episode]:
    """Load, verify and validate every indexed episode of a dataset folder.

    Each indexed file is checked against its index line (sha256, length) and must stay inside ``root``.
    By default a bad entry is skipped, listed in ``report.bad`` and warned about (``UserWarning``), and
    the good episodes are returned; if *no* indexed episode is good, that is an error. Crash leftovers
    (torn last index line, unindexed finished files) are listed in ``report.skipped``.

    Args:
        root: dataset folder written by :class:`EpisodeRecorder`.
        keys: features every episode must have (checked with ``check_episodes``).
        report: filled with counts and skipped/bad entries when given.
        strict: raise InvalidInputError on the first bad entry instead of skipping it.
    """
    root = Path(root)
    report = report if report is not None else DatasetReport()
    if not root.is_dir():
        raise InvalidInputError(f"dataset folder {root} does not exist")
    index = root / INDEX_FILE
    try:
        text = index.read_bytes().decode("utf-8") if index.is_file() else ""
    except UnicodeDecodeError as e:
        raise InvalidInputError(f"{index} is not UTF-8 text: {e}") from e
    lines = text.split("\n")
    torn = lines.pop()  # text after the last newline: empty unless a crash cut the last line
    if torn:
        report.skipped.append(f"{INDEX_FILE} line {len(lines) + 1}: torn last line (crash while indexing)")

    def bad(msg: str) -> None:
        if strict:
            raise InvalidInputError(f"{root}: {msg}")
        report.bad.append(msg)

    entries: dict[str, tuple[int, dict[str, Any]]] = {}
    for i, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            e = json.loads(line)
            name = _check_entry(e, i)
        except json.JSONDecodeError as err:
            bad(f"{INDEX_FILE} line {i} is not valid JSON: {err}")
            continue
        except InvalidInputError as err:
            bad(str(err))
            continue
        if name in entries:
            first, prev = entries[name]
            same = "identical" if prev == e else "conflicting"
            report.duplicates.append(f"{INDEX_FILE} line {i} repeats {name} ({same} to line {first}); ignored")
            continue
        entries[name] = (i, e)
    for p in _episode_files(root):
        if p.name not in entries:
            report.skipped.append(f"{p.name}: not in the index (finished before a crash); ignored")

    episodes = []
    for name, (i, e) in entries.items():
        path = root / name
        if not path.is_file():
            bad(f"{INDEX_FILE} line {i} lists {name}, which is missing")
            continue
        raw = path.read_bytes()
        if "sha256" in e:
            if hashlib.sha256(raw).hexdigest() != e["sha256"]:
                bad(f"{path}: sha256 does not match its index line (the file changed or is corrupt)")
                continue
        else:
            report.unverified.append(name)
        try:
            ep = _decode(raw, path)
        except InvalidInputError as err:
            bad(str(err))
            continue
        if len(ep) != e["length"]:
            bad(f"{path} has {len(ep)} frames but the index says {e['length']}")
            continue
        # The file's header (covered by its sha256) is the metadata of record; the index's copy is not
        # checksummed, so it is used only for files written without header metadata.
        if not ep.metadata:
            ep.metadata = dict(e.get("metadata", {}))
        episodes.append(ep)
    if report.bad:
        if not episodes:
            raise InvalidInputError(f"{root}: no indexed episode could be loaded: " + "; ".join(report.bad[:3]))
        warnings.warn(
            f"{root}: skipped {len(report.bad)} bad episode(s), loaded {len(episodes)}: "
            + "; ".join(report.bad[:3]),
            stacklevel=2,
        )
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
