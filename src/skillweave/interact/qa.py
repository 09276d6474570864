"""Visual Q&A on the nodes (§5.4–5.5, Fig 38): ask about nodes smallest-first, decoded to images.

Every trajectory passes through the nodes, so small nodes — where all demonstrations agree — are the
likely salient ones ("smaller nodes, through which all of the trajectories pass, are inherently salient").
:func:`ask_smallest_first` orders the nodes by volume (in d dimensions volume ∝ rᵈ, so by radius), draws
``sample_limitedExp`` states from each and asks a :class:`~skillweave.interact.salience.SalienceOracle`,
until the oracle says it has seen everything it was looking for (``oracle.done()``, e.g. a person who knows
the task has four parts to inspect and has recognised each); nodes not asked about are cleared.

:class:`ColourPartExpert` is the simulated person for a camera task: it sees only the decoded images
(never the simulator's state) and knows what the parts look like — a reference colour each, matched by
hue (shading under the scene's lights changes brightness, not hue: the blue peg renders navy). A node is
salient when most of its decoded samples show one part filling the centre of the view (the camera is
inspecting it); the answer names that part.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from skillweave.core.validation import InvalidInputError
from skillweave.interact.salience import SalienceOracle, sample_limited_exp


@dataclass
class QAResult:
    """Args:
    order: node indices smallest-first, shape (n_nodes,).
    asked: node indices asked about, in order.
    salient: per node, the answer (False for nodes never asked: cleared), shape (n_nodes,).
    n_questions: questions asked (= len(asked)).
    """

    order: np.ndarray
    asked: list[int]
    salient: np.ndarray
    n_questions: int


def ask_smallest_first(
    centers: np.ndarray,
    radii: np.ndarray,
    oracle: SalienceOracle,
    n_samples: int,
    rng: np.random.Generator,
    done: Callable[[], bool] | None = None,
) -> QAResult:
    """Ask ``oracle`` about nodes (centers (n, d), radii (n,)) from the smallest, until ``done()``.

    Ties in radius keep the node order (stable sort), so the answer is deterministic given ``rng``.
    """
    c, r = np.atleast_2d(np.asarray(centers, np.float64)), np.asarray(radii, np.float64).reshape(-1)
    if c.shape[0] != r.shape[0]:
        raise InvalidInputError(f"centers {c.shape} and radii {r.shape} must have one row per node")
    if n_samples < 1:
        raise InvalidInputError(f"n_samples must be >= 1, got {n_samples}")
    order = np.argsort(r, kind="stable")
    salient = np.zeros(len(r), dtype=bool)
    asked: list[int] = []
    for i in order:
        if done is not None and done():
            break
        salient[i] = oracle.is_salient(int(i), sample_limited_exp(c[i], float(r[i]), n_samples, rng))
        asked.append(int(i))
    return QAResult(order=order, asked=asked, salient=salient, n_questions=len(asked))


@dataclass
class ColourPartExpert:
    """Simulated person answering from decoded images only.

    Args:
        decode: latents (n, d) → images (n, H, W, 3) uint8 (the VAE decoder the app would show).
        part_colours: name → reference RGB (0–255) of each part, as a person knows them.
        centre_fraction: side of the central window judged, as a fraction of the image.
        min_coverage: fraction of the window's pixels of one part's colour for "this part fills the view".
        hue_tol: hue distance (degrees) counted as the part's colour.
        min_saturation / min_value: a pixel must be at least this saturated and bright (HSV, 0–1) to have a
            colour at all (the table and shadows have none).
        vote: fraction of the samples that must show the same part.
    """

    decode: Callable[[np.ndarray], np.ndarray]
    part_colours: dict[str, Sequence[float]]
    centre_fraction: float = 0.5
    min_coverage: float = 0.1
    hue_tol: float = 20.0
    min_saturation: float = 0.4
    min_value: float = 0.2
    vote: float = 0.5
    answers: dict[int, str | None] = field(default_factory=dict)
    n_questions: int = 0

    def __post_init__(self) -> None:
        if not self.part_colours:
            raise InvalidInputError("ColourPartExpert needs at least one part colour")
        self._names = list(self.part_colours)
        rgb = np.array([np.asarray(self.part_colours[n], np.float64)[:3] for n in self._names])
        self._hue = _hsv(rgb[None] / 255.0)[0][0]  # (parts,)

    def part_shown(self, images: np.ndarray) -> list[str | None]:
        """For each image (n, H, W, 3): the part filling its centre, or None."""
        imgs = np.asarray(images, np.float64)
        h, w = imgs.shape[1:3]
        mh, mw = max(1, round(h * self.centre_fraction / 2)), max(1, round(w * self.centre_fraction / 2))
        win = imgs[:, h // 2 - mh : h // 2 + mh, w // 2 - mw : w // 2 + mw].reshape(len(imgs), -1, 3) / 255.0
        hue, sat, val = _hsv(win)  # (n, pixels) each
        dh = np.abs(hue[:, :, None] - self._hue[None, None])
        dh = np.minimum(dh, 360.0 - dh)
        coloured = (sat >= self.min_saturation) & (val >= self.min_value)
        cover = ((dh <= self.hue_tol) & coloured[:, :, None]).mean(1)  # (n, parts)
        best = cover.argmax(1)
        return [self._names[b] if cover[i, b] >= self.min_coverage else None for i, b in enumerate(best)]

    def is_salient(self, node_index: int, samples: np.ndarray) -> bool:
        """Decode the node's samples; salient iff at least ``vote`` of them show the same part."""
        self.n_questions += 1
        shown = self.part_shown(self.decode(np.asarray(samples)))
        names = [s for s in shown if s is not None]
        answer = None
        if names:
            top = max(set(names), key=names.count)
            if names.count(top) >= self.vote * len(shown):
                answer = top
        self.answers[node_index] = answer
        return answer is not None

    def recognised(self) -> set[str]:
        """Parts named in some salient answer so far."""
        return {a for a in self.answers.values() if a is not None}

    def done(self) -> bool:
        """Every part has been recognised in some node (the person knows the task's parts)."""
        return self.recognised() >= set(self._names)


def _hsv(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hue (degrees), saturation and value of RGB in [0, 1], shape (..., 3) → three arrays (...)."""
    mx, mn = rgb.max(-1), rgb.min(-1)
    delta = mx - mn
    safe = np.where(delta > 0, delta, 1.0)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    hue = np.where(mx == r, ((g - b) / safe) % 6, np.where(mx == g, (b - r) / safe + 2, (r - g) / safe + 4)) * 60.0
    hue = np.where(delta > 0, hue, 0.0)
    sat = np.where(mx > 0, delta / np.where(mx > 0, mx, 1.0), 0.0)
    return hue, sat, mx
