"""``skillweave data import|export|inspect PATH --format lerobot|robomimic``: move episodes between the
library's own recorder folders (:mod:`skillweave.data.recorder`) and LeRobot v3 / robomimic datasets.

``import`` reads a foreign dataset (validated: schema, shapes, NaNs, episode boundaries) into a new
recorder folder; ``export`` writes a recorder folder out; ``inspect`` validates a dataset of any of the
three kinds and prints its episodes and features.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from skillweave.core.episode import INTERVENTION, SKILL, SKILL_NAMES, Episode, check_episodes
from skillweave.core.optional import MissingExtraError
from skillweave.core.validation import InvalidInputError
from skillweave.data.recorder import INDEX_FILE, load_episodes
from skillweave.data.schema import progress


@dataclass(frozen=True)
class DatasetFormat:
    """A foreign dataset format: how to recognise, read and write it."""

    name: str
    detect: Callable[[Path], bool]
    read: Callable[..., list[Episode]]
    write: Callable[..., Path]


def _read_lerobot(path: Path, progress_bar: bool, **_: Any) -> list[Episode]:
    from skillweave.data.lerobot import read_lerobot

    return read_lerobot(path, progress_bar=progress_bar)


def _write_lerobot(
    episodes: Sequence[Episode],
    path: Path,
    progress_bar: bool,
    fps: int = 10,
    robot_type: str | None = None,
    video: bool = False,
    **_: Any,
) -> Path:
    from skillweave.data.lerobot import write_lerobot

    return write_lerobot(episodes, path, fps=fps, robot_type=robot_type, video=video, progress_bar=progress_bar)


def _read_robomimic(path: Path, progress_bar: bool, filter_key: str | None = None, **_: Any) -> list[Episode]:
    from skillweave.data.robomimic import read_robomimic

    return read_robomimic(path, filter_key=filter_key, progress_bar=progress_bar)


def _write_robomimic(
    episodes: Sequence[Episode], path: Path, progress_bar: bool, env_args: dict[str, Any] | None = None, **_: Any
) -> Path:
    from skillweave.data.robomimic import write_robomimic

    return write_robomimic(episodes, path, env_args=env_args, progress_bar=progress_bar)


FORMATS: dict[str, DatasetFormat] = {
    "lerobot": DatasetFormat("lerobot", lambda p: (p / "meta" / "info.json").is_file(), _read_lerobot, _write_lerobot),
    "robomimic": DatasetFormat(
        "robomimic", lambda p: p.is_file() and p.suffix in (".hdf5", ".h5"), _read_robomimic, _write_robomimic
    ),
}
OWN = "skillweave"


def detect_format(path: Path) -> str:
    """``"lerobot"``, ``"robomimic"`` or ``"skillweave"`` (a recorder folder) for an existing dataset."""
    if (path / INDEX_FILE).is_file():
        return OWN
    for f in FORMATS.values():
        if f.detect(path):
            return f.name
    raise InvalidInputError(
        f"cannot tell the format of {path}: no {INDEX_FILE} (skillweave), meta/info.json (LeRobot) "
        "or .hdf5 file (robomimic); pass --format"
    )


def _get_format(name: str) -> DatasetFormat:
    if name not in FORMATS:
        raise InvalidInputError(f"unknown dataset format {name!r}; use one of {sorted(FORMATS)}")
    return FORMATS[name]


def import_dataset(
    src: str | Path, fmt: str, out: str | Path, progress_bar: bool = False, **options: Any
) -> list[Episode]:
    """Read a foreign dataset and store its episodes in a new recorder folder ``out``; returns them."""
    from skillweave.data.recorder import EpisodeRecorder

    out = Path(out)
    if (out / INDEX_FILE).exists():
        raise InvalidInputError(f"{out} already holds a skillweave dataset; import into a new folder")
    episodes = _get_format(fmt).read(Path(src), progress_bar=progress_bar, **options)
    rec = EpisodeRecorder(out)
    for ep in progress(episodes, len(episodes), f"writing {out}", progress_bar):
        rec.write(ep)
    return episodes


def export_dataset(src: str | Path, fmt: str, out: str | Path, progress_bar: bool = False, **options: Any) -> Path:
    """Write the episodes of recorder folder ``src`` as a ``fmt`` dataset at ``out``."""
    return _get_format(fmt).write(load_episodes(src), Path(out), progress_bar=progress_bar, **options)


def summarize(episodes: Sequence[Episode]) -> dict[str, Any]:
    """JSON-able facts of a validated episode list: counts, lengths, features, tasks, skills, interventions."""
    lengths = np.array([len(e) for e in episodes])
    feats = {
        k: {"dtype": str(v.dtype), "frame_shape": list(v.shape[1:])} for k, v in sorted(episodes[0].features.items())
    }
    out: dict[str, Any] = {
        "episodes": len(episodes),
        "frames": int(lengths.sum()),
        "length": {"min": int(lengths.min()), "mean": float(lengths.mean()), "max": int(lengths.max())},
        "features": feats,
        "tasks": sorted({str(e.metadata["task"]) for e in episodes if "task" in e.metadata}),
    }
    if all(SKILL in e.features and SKILL_NAMES in e.metadata for e in episodes):
        counts: dict[str, int] = {}
        for e in episodes:
            for code, n in zip(*np.unique(e[SKILL], return_counts=True)):
                name = e.metadata[SKILL_NAMES][int(code)]
                counts[name] = counts.get(name, 0) + int(n)
        out["skill_frames"] = counts
    if all(INTERVENTION in e.features for e in episodes):
        out["intervention_frames"] = int(sum(int(np.count_nonzero(e[INTERVENTION])) for e in episodes))
    return out


def load_dataset(
    path: str | Path, fmt: str | None = None, keys: Sequence[str] = (), progress_bar: bool = False, **options: Any
) -> list[Episode]:
    """Validated episodes of a skillweave recorder folder, a LeRobot v3 folder or a robomimic file.

    Args:
        path: the dataset.
        fmt: ``"skillweave"``, ``"lerobot"`` or ``"robomimic"`` (default: detected from ``path``).
        keys: features every episode must have, with one per-frame shape (``check_episodes``).
        options: format options, e.g. ``filter_key`` for robomimic.
    """
    path = Path(path)
    if not path.exists():
        raise InvalidInputError(f"{path} does not exist")
    fmt = fmt or detect_format(path)
    if fmt == OWN:
        return load_episodes(path, keys=keys)
    episodes = _get_format(fmt).read(path, progress_bar=progress_bar, **options)
    check_episodes(episodes, keys)
    return episodes


def inspect_dataset(path: str | Path, fmt: str | None = None, **options: Any) -> dict[str, Any]:
    """Validate a dataset (own, LeRobot or robomimic) and summarise it; see :func:`summarize`."""
    path = Path(path)
    if not path.exists():
        raise InvalidInputError(f"{path} does not exist")
    fmt = fmt or detect_format(path)
    return {"path": str(path), "format": fmt, **summarize(load_dataset(path, fmt, **options))}


# -- command line ---------------------------------------------------------------------------------------
def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="data_command", required=True)
    imp = sub.add_parser("import", help="read a LeRobot / robomimic dataset into a skillweave recorder folder")
    imp.add_argument("path", type=Path, help="LeRobot dataset folder or robomimic .hdf5 file")
    imp.add_argument("--format", choices=sorted(FORMATS), default=None, help="default: detected from PATH")
    imp.add_argument("--out", type=Path, required=True, help="new recorder folder to write")
    imp.add_argument("--filter-key", default=None, help="robomimic: only the demos of mask/<KEY>")
    exp = sub.add_parser("export", help="write a skillweave recorder folder as a LeRobot / robomimic dataset")
    exp.add_argument("path", type=Path, help="recorder folder (EpisodeRecorder / save_episodes)")
    exp.add_argument("--format", choices=sorted(FORMATS), required=True)
    exp.add_argument("--out", type=Path, required=True, help="LeRobot folder or robomimic .hdf5 file to create")
    exp.add_argument("--fps", type=int, default=10, help="LeRobot: frames per second")
    exp.add_argument("--robot-type", default=None, help="LeRobot: info.json robot_type")
    exp.add_argument("--video", action="store_true", help="LeRobot: cameras as MP4 video features (lossy), not PNG")
    exp.add_argument("--env-args", default=None, help="robomimic: env_args JSON (default: a Gymnasium env)")
    ins = sub.add_parser("inspect", help="validate a dataset (skillweave, LeRobot or robomimic) and summarise it")
    ins.add_argument("path", type=Path)
    ins.add_argument("--format", choices=sorted([*FORMATS, OWN]), default=None, help="default: detected")
    ins.add_argument("--filter-key", default=None, help="robomimic: only the demos of mask/<KEY>")
    ins.add_argument("--json", action="store_true", help="print the summary as JSON")


def _print_summary(console: Console, s: dict[str, Any]) -> None:
    ln = s["length"]
    console.print(
        f"[bold]{s['path']}[/bold] ({s['format']}): {s['episodes']} episodes, {s['frames']} frames, "
        f"length {ln['min']}..{ln['max']} (mean {ln['mean']:.1f})"
    )
    table = Table("feature", "dtype", "per-frame shape")
    for k, f in s["features"].items():
        table.add_row(k, f["dtype"], str(tuple(f["frame_shape"])))
    console.print(table)
    for key in ("tasks", "skill_frames", "intervention_frames"):
        if s.get(key):
            console.print(f"{key}: {s[key]}")


def main(args: argparse.Namespace) -> int:
    console = Console(soft_wrap=True)  # paths and error messages stay on one line
    try:
        if args.data_command == "import":
            fmt = args.format or detect_format(args.path)
            if fmt == OWN:
                raise InvalidInputError(f"{args.path} is already a skillweave dataset")
            eps = import_dataset(args.path, fmt, args.out, progress_bar=True, filter_key=args.filter_key)
            console.print(f"imported {len(eps)} episodes ({sum(len(e) for e in eps)} frames) from {fmt} -> {args.out}")
        elif args.data_command == "export":
            env_args = json.loads(args.env_args) if args.env_args else None
            out = export_dataset(
                args.path,
                args.format,
                args.out,
                progress_bar=True,
                fps=args.fps,
                robot_type=args.robot_type,
                video=args.video,
                env_args=env_args,
            )
            console.print(f"exported {args.path} as {args.format} -> {out}")
        else:
            s = inspect_dataset(args.path, args.format, filter_key=args.filter_key)
            if args.json:
                print(json.dumps(s, indent=2))
            else:
                _print_summary(console, s)
    except (InvalidInputError, MissingExtraError, json.JSONDecodeError) as e:
        console.print(f"[red]error:[/red] {escape(str(e))}", highlight=False)
        return 2
    return 0
