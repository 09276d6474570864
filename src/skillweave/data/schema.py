"""How skillweave episodes meet foreign dataset schemas: validated construction that names its source,
one schema per export, and per-frame string features such as the acting skill (integer codes plus a
``<key>_names`` list in an :class:`Episode`, strings in LeRobot files).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from typing import Any, TypeVar

import numpy as np
from tqdm.auto import tqdm

from skillweave.core.episode import SKILL, Episode
from skillweave.core.validation import InvalidInputError

T = TypeVar("T")

# Per-frame dtypes every format here stores losslessly.
SUPPORTED_DTYPES = frozenset(
    ["bool", "uint8", "uint16", "uint32", "uint64", "int8", "int16", "int32", "int64", "float16", "float32", "float64"]
)


def make_episode(features: Mapping[str, np.ndarray], metadata: Mapping[str, Any], where: str) -> Episode:
    """An :class:`Episode`, with any validation error prefixed by ``where`` (file and episode)."""
    try:
        return Episode(dict(features), dict(metadata))
    except InvalidInputError as e:
        raise InvalidInputError(f"{where}: {e}") from None


def check_consistent(episodes: Sequence[Episode], fmt: str) -> dict[str, tuple[np.dtype, tuple[int, ...]]]:
    """Feature key -> (dtype, per-frame shape) shared by every episode; an export needs one schema.

    Raises :class:`InvalidInputError` naming the first episode and feature that differ from episode 0.
    """
    if not episodes:
        raise InvalidInputError(f"nothing to export as {fmt}: the episode list is empty")
    # Sorted, so the files written do not depend on the order the features were recorded in.
    ref = {k: (v.dtype, v.shape[1:]) for k, v in sorted(episodes[0].features.items())}
    for i, ep in enumerate(episodes):
        if set(ep.features) != set(ref):
            raise InvalidInputError(
                f"episode {i} has features {sorted(ep.features)}, episode 0 has {sorted(ref)}; {fmt} needs one schema"
            )
        for k, (dtype, shape) in ref.items():
            v = ep.features[k]
            if v.dtype.name not in SUPPORTED_DTYPES:
                raise InvalidInputError(
                    f"episode {i}: feature {k!r} has dtype {v.dtype}, which {fmt} export does not store"
                )
            if (v.dtype, v.shape[1:]) != (dtype, shape):
                raise InvalidInputError(
                    f"episode {i}: feature {k!r} is {v.dtype} {v.shape[1:]}, episode 0 has {dtype} {shape}"
                )
    return ref


def names_key(feature: str) -> str:
    """Metadata key naming the labels of a per-frame string feature kept as integer codes (``skill`` ->
    ``skill_names``): safetensors stores no strings, so an :class:`Episode` holds codes (T,) into that list."""
    return f"{feature}_names"


def label_features(episode: Episode) -> list[str]:
    """Features to write as strings: ``skill`` and every feature whose ``<key>_names`` is in the metadata."""
    return [k for k in episode.features if k == SKILL or names_key(k) in episode.metadata]


def code_labels(episode: Episode, key: str, where: str) -> list[str]:
    """Per-frame labels of the integer codes ``episode[key]`` (into ``metadata['<key>_names']``)."""
    codes, nk = episode[key], names_key(key)
    names = episode.metadata.get(nk)
    if codes.ndim != 1 or codes.dtype.kind not in "iu":
        raise InvalidInputError(
            f"{where}: feature {key!r} must be integer codes of shape (T,), got {codes.dtype} {codes.shape}"
        )
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise InvalidInputError(f"{where}: feature {key!r} needs metadata[{nk!r}], a list of names")
    if codes.size and (codes.min() < 0 or codes.max() >= len(names)):
        raise InvalidInputError(
            f"{where}: {key!r} codes span [{codes.min()}, {codes.max()}] but {nk} has {len(names)} names"
        )
    return [names[c] for c in codes.tolist()]


def label_codes(
    labels: Sequence[str], names: Sequence[str] | None, key: str, where: str
) -> tuple[np.ndarray, list[str]]:
    """array (T,) int64 codes of per-frame labels, and the name list (order of first appearance if not given)."""
    known = list(names) if names is not None else list(dict.fromkeys(labels))
    index = {n: i for i, n in enumerate(known)}
    unknown = sorted(set(labels) - set(index))
    if unknown:
        raise InvalidInputError(f"{where}: label(s) {unknown} are not in {names_key(key)} {known}")
    return np.array([index[s] for s in labels], dtype=np.int64), known


def progress(items: Iterable[T], total: int | None, desc: str, enabled: bool) -> Iterator[T]:
    """``items`` with a tqdm progress bar when ``enabled``."""
    yield from tqdm(items, total=total, desc=desc, disable=not enabled, leave=False)
