"""Stacked inference arrays of several models, built once and reused by every later decision.

Batched inference (``MLPDynamics.sample_many``, ``MLPOutcomeModel.sample_outcome_many``) evaluates several
skills' models in one matmul per layer, which needs their parameters stacked on a leading axis. Stacking on
every call copies every weight — megabytes for the outcome models' output layers, most of a decision's
time — so :func:`stacked` keeps the stack of a group of models and rebuilds it only when one of their
arrays is replaced (``fit``, ``load`` or plain assignment). The models' arrays are made read-only when they
are stacked: an in-place edit then fails (``ValueError: assignment destination is read-only``) instead of
being silently ignored by a stale stack; assign a new array instead.
"""

from __future__ import annotations

import functools
import operator
import weakref
from collections import OrderedDict
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

# groups of models kept (a composer has one per batch key; planners sample subsets of the library)
CAPACITY = 16
_ENTRIES: OrderedDict[tuple[Any, ...], _Entry] = OrderedDict()


class _Entry:
    __slots__ = ("arrays", "models", "sources")

    def __init__(self, key: tuple[Any, ...], models: Sequence[Any], sources: list[np.ndarray],
                 arrays: list[np.ndarray]) -> None:
        # The entry goes when any of its models is garbage-collected, so a model's id is never reused while
        # an entry keyed by it exists, and the cache keeps no model alive. Holding the source arrays keeps
        # their ids from being reused while they are compared.
        drop = functools.partial(_drop, _ENTRIES, key)
        self.models = tuple(weakref.ref(m, drop) for m in models)
        self.sources, self.arrays = sources, arrays


def _drop(entries: OrderedDict[tuple[Any, ...], _Entry], key: tuple[Any, ...], _ref: Any) -> None:
    entries.pop(key, None)


def stacked(kind: str, models: Sequence[Any], arrays: Callable[[Any], list[np.ndarray]]) -> list[np.ndarray]:
    """``[np.stack([arrays(m)[j] for m in models]) for j]``, from the cache when no array was replaced.

    Args:
        kind: names the ``arrays`` function (one cache entry per kind and group of models).
        models: the group, in order.
        arrays: a model's inference arrays, always in the same order.

    Returns:
        one read-only array per entry of ``arrays(m)``, shape (len(models), *that entry's shape).
    """
    key = (kind, *map(id, models))
    sources = [a for m in models for a in arrays(m)]
    entry = _ENTRIES.get(key)
    if entry is not None and len(entry.sources) == len(sources) and all(map(operator.is_, entry.sources, sources)):
        return entry.arrays
    for a in sources:
        a.flags.writeable = False
    n = len(sources) // len(models)
    out = [np.stack(sources[j::n]) for j in range(n)]
    for a in out:
        a.flags.writeable = False
    _ENTRIES[key] = _Entry(key, models, sources, out)
    while len(_ENTRIES) > CAPACITY:
        _ENTRIES.popitem(last=False)  # the group stacked longest ago
    return out


def clear() -> None:
    """Drop every cached stack (they are rebuilt on the next call)."""
    _ENTRIES.clear()
