"""Files that are whole or absent: every file skillweave writes for later reading (checkpoints, the sweep
cache, recorded episodes, Q&A answers, the gear's initiation data) goes through :func:`write_atomic`."""

from __future__ import annotations

import hashlib
import os
import threading
from collections.abc import Callable
from pathlib import Path


def file_sha256(path: str | Path) -> str:
    """Hex sha256 of a file's bytes (read in 1 MiB blocks)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def fsync_dir(path: str | Path) -> None:
    """Make a rename inside ``path`` durable (the directory entry is data too)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_atomic(path: str | Path, data: bytes | str | Callable[[Path], object], durable: bool = True) -> Path:
    """Write ``path`` so that a reader, a crash or kill -9 sees the old file or the new one, never a torn one.

    Args:
        path: the destination (its folder must exist).
        data: bytes, text (UTF-8), or a function that writes the new file at the temporary path it is given
            (e.g. ``lambda tmp: safetensors.numpy.save_file(arrays, str(tmp))``).
        durable: fsync the file before the rename and the folder after it, so the new file also survives a
            power cut; ``False`` keeps only the atomicity.

    The temporary file is a sibling named after this process and thread, so concurrent writers of the same
    path never write into each other's temporary file; the last rename wins. Returns ``path``.
    """
    path = Path(path)
    tmp = path.with_name(f"{path.name}.{os.getpid()}-{threading.get_ident()}.tmp")
    try:
        if callable(data):
            data(tmp)
        else:
            tmp.write_bytes(data.encode() if isinstance(data, str) else data)
        if durable:
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    if durable:
        fsync_dir(path.parent)
    return path
