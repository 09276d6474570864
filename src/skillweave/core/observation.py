"""From a Gymnasium observation to the composer's planning state: a flat float vector plus its
:class:`~skillweave.core.interfaces.StateSpec`.

A user's own environment rarely returns a flat float vector: Taxi returns one integer, robosuite a dict of
arrays, others tuples. :class:`GymStateEncoder` reads the observation space once and flattens every
observation the same way, so the goal scorer, the per-skill models and the composer all see one vector
layout, and the spec tells the models which of its dimensions are discrete.

Layout (spaces are walked depth first; ``Dict`` keys in Gymnasium's sorted order):

- ``Box``: its values, flattened, continuous (a flag stored in a Box stays continuous: declare it a
  ``MultiBinary``, or a ``Discrete(2)`` with ``discrete="onehot"``, to have it treated as binary).
- ``Discrete(n)``: ``discrete="code"`` (default) one dimension holding the code 0..n-1 (``start`` is
  subtracted), categorical with n classes; ``discrete="onehot"``: n binary dimensions.
- ``MultiBinary``: binary dimensions. ``MultiDiscrete``: one categorical (or one-hot block) per entry.
- ``Tuple`` / ``Dict``: the concatenation of their parts.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import gymnasium as gym
import numpy as np

from skillweave.core.interfaces import StateSpec
from skillweave.core.validation import InvalidInputError


@dataclass(frozen=True)
class _Leaf:
    path: tuple[Any, ...]  # keys / indices from the observation's root to this part
    kind: str  # "box" | "discrete" | "multibinary" | "multidiscrete"
    size: int  # dimensions in the flat vector
    classes: tuple[int, ...] = ()  # per categorical entry (discrete / multidiscrete)
    offset: tuple[int, ...] = ()  # Discrete.start / MultiDiscrete.start per entry


class GymStateEncoder:
    """A :class:`~skillweave.core.interfaces.StateEncoder` for any (nested) Gymnasium observation space.

    Args:
        space: the space of the observations ``encode`` receives (after ``preprocess``), e.g.
            ``env.observation_space``.
        preprocess: applied to each observation first (e.g. Taxi's ``env.unwrapped.decode`` to turn the
            integer into its (row, col, passenger, destination) tuple; then pass the tuple's space).
        discrete: ``"code"``: a ``Discrete`` is one categorical dimension; ``"onehot"``: n binary ones (a
            goal scorer or a nearest-neighbour model then compares categories as equal / different).
        ordinal: paths (e.g. ``(0,)`` for a tuple's first part, ``("pos",)`` for a dict key) of
            ``Discrete`` parts whose codes are ordered quantities (grid rows): one dimension, declared
            continuous, so models may interpolate between them.

    Attributes:
        spec: the :class:`StateSpec` of the vectors ``encode`` returns.
        names: one readable name per dimension (``"passenger=2"``, ``"pos[1]"``).
    """

    def __init__(self, space: gym.Space, preprocess: Callable[[Any], Any] | None = None,
                 discrete: Literal["code", "onehot"] = "code",
                 ordinal: tuple[tuple[Any, ...], ...] = ()) -> None:
        if discrete not in ("code", "onehot"):
            raise InvalidInputError(f"GymStateEncoder: discrete must be 'code' or 'onehot', got {discrete!r}")
        self.space, self.preprocess, self.discrete = space, preprocess, discrete
        self.ordinal = {tuple(p) for p in ordinal}
        self.leaves: list[_Leaf] = []
        self._walk(space, ())
        unknown = self.ordinal - {leaf.path for leaf in self.leaves if leaf.kind == "discrete"}
        if unknown:
            raise InvalidInputError(
                f"GymStateEncoder: ordinal paths {sorted(map(str, unknown))} are not Discrete parts"
            )
        self.spec, self.names = self._layout()

    @property
    def dim(self) -> int:
        return self.spec.dim

    def _walk(self, space: gym.Space, path: tuple[Any, ...]) -> None:
        if isinstance(space, gym.spaces.Dict):
            for k, sub in space.spaces.items():
                self._walk(sub, (*path, k))
        elif isinstance(space, gym.spaces.Tuple):
            for i, sub in enumerate(space.spaces):
                self._walk(sub, (*path, i))
        elif isinstance(space, gym.spaces.Box):
            self.leaves.append(_Leaf(path, "box", int(np.prod(space.shape))))
        elif isinstance(space, gym.spaces.Discrete):
            self.leaves.append(_Leaf(path, "discrete", 1, (int(space.n),), (int(space.start),)))
        elif isinstance(space, gym.spaces.MultiBinary):
            self.leaves.append(_Leaf(path, "multibinary", int(np.prod(space.shape))))
        elif isinstance(space, gym.spaces.MultiDiscrete):
            nvec = np.asarray(space.nvec).reshape(-1)
            start = np.asarray(getattr(space, "start", np.zeros_like(nvec))).reshape(-1)
            self.leaves.append(_Leaf(path, "multidiscrete", len(nvec), tuple(map(int, nvec)), tuple(map(int, start))))
        else:
            raise InvalidInputError(
                f"GymStateEncoder: cannot flatten a {type(space).__name__} observation space at {list(path)}; "
                "pass a preprocess that maps it into Box/Discrete/MultiBinary/MultiDiscrete/Tuple/Dict"
            )

    def _onehot(self, leaf: _Leaf) -> bool:
        return self.discrete == "onehot" and leaf.path not in self.ordinal

    def _layout(self) -> tuple[StateSpec, list[str]]:
        binary: list[int] = []
        categorical: dict[int, int] = {}
        names: list[str] = []
        for leaf in self.leaves:
            base = ".".join(map(str, leaf.path)) or "obs"
            if leaf.kind == "box":
                names += [f"{base}[{i}]" for i in range(leaf.size)] if leaf.size > 1 else [base]
            elif leaf.kind == "multibinary":
                binary += range(len(names), len(names) + leaf.size)
                names += [f"{base}[{i}]" for i in range(leaf.size)]
            else:
                for j, n in enumerate(leaf.classes):
                    part = f"{base}[{j}]" if leaf.kind == "multidiscrete" else base
                    if leaf.path in self.ordinal:
                        names.append(part)
                    elif self._onehot(leaf):
                        binary += range(len(names), len(names) + n)
                        names += [f"{part}={c + leaf.offset[j]}" for c in range(n)]
                    else:
                        categorical[len(names)] = n
                        names.append(part)
        if not names:
            raise InvalidInputError("GymStateEncoder: the observation space has no dimensions")
        return StateSpec(len(names), tuple(binary), categorical), names

    def encode(self, observation: Any) -> np.ndarray:
        """One observation → array, shape (dim,), float64."""
        obs = self.preprocess(observation) if self.preprocess is not None else observation
        out: list[np.ndarray] = []
        for leaf in self.leaves:
            x = obs
            for key in leaf.path:
                try:
                    x = x[key]
                except (KeyError, IndexError, TypeError) as e:
                    raise InvalidInputError(
                        f"GymStateEncoder: observation has no part {list(leaf.path)} (failed at {key!r}: {e}); "
                        "does it match the space given to the encoder?"
                    ) from e
            v = np.asarray(x, np.float64).reshape(-1)
            if v.size != leaf.size:
                raise InvalidInputError(f"GymStateEncoder: part {list(leaf.path)} has {v.size} values, "
                                        f"its space {leaf.size}")
            if leaf.kind in ("discrete", "multidiscrete"):
                codes = v - np.asarray(leaf.offset, np.float64)
                for j, n in enumerate(leaf.classes):
                    c = round(float(codes[j]))
                    if not 0 <= c < n:
                        raise InvalidInputError(f"GymStateEncoder: part {list(leaf.path)} code {c + leaf.offset[j]} "
                                                f"outside its {n} classes")
                    if self._onehot(leaf):
                        out.append(np.eye(n)[c])
                    else:
                        out.append(np.array([float(c)]))
            else:
                out.append(v)
        return np.concatenate(out)

    def encode_many(self, observations: Any) -> np.ndarray:
        """A sequence of observations → array, shape (T, dim) (e.g. an episode's frames)."""
        return np.stack([self.encode(o) for o in observations])

    def __repr__(self) -> str:
        return f"GymStateEncoder(dim={self.dim}, names={self.names})"
