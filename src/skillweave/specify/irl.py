"""IRL baseline r_s(p, I) (§4.7.2): MaxEnt IRL with a linear reward over per-pixel image features.

r_s(p, I) = w_s · φ(p, I), φ = the image's deviation from its median (table) colour, per channel and in
magnitude, blurred at three scales, plus a constant. A trajectory's return is the path integral
R = Σ_i r(p_i) Δs_i, so the constant acts as a per-length cost (what an aggressive user optimises).
MaxEnt: P(tr | I) = exp R(tr) / Σ_{tr' ∈ grid} exp R(tr'), where the partition function runs over the
Bézier paths of a grid of control points (the trajectory space the demonstrators draw from). w_s is
fitted to the valid demonstrations of type s; validity is predicted by thresholding log P(tr | I) at
the value that best separates that type's training demonstrations (its invalid ones included).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from scipy.ndimage import gaussian_filter, map_coordinates

from skillweave.core.validation import InvalidInputError
from skillweave.specify.bezier import bezier_path
from skillweave.specify.model import SpecificationData


@dataclass(frozen=True)
class IRLConfig:
    """Feature scales (pixels), partition grid, path sampling and optimisation."""

    scales: tuple[float, ...] = (1.0, 3.0, 6.0)
    grid: int = 21
    z_low: float = -0.25
    z_high: float = 1.25
    n_points: int = 40
    l2: float = 1e-2
    steps: int = 300
    lr: float = 0.05
    start: tuple[float, float] = (0.08, 0.08)
    goal: tuple[float, float] = (0.92, 0.92)


def feature_maps(image: np.ndarray, scales: tuple[float, ...]) -> np.ndarray:
    """Per-pixel features of one RGB image, shape (H, W, 3) → (H, W, 4·len(scales) + 1)."""
    img = np.asarray(image, np.float64)
    if img.ndim != 3 or img.shape[2] != 3:
        raise InvalidInputError(f"image must have shape (H, W, 3), got {img.shape}")
    img = img / 255.0 if img.max() > 1.0 else img
    dev = img - np.median(img.reshape(-1, 3), axis=0)
    chans = [*np.moveaxis(dev, -1, 0), np.linalg.norm(dev, axis=-1)]
    maps = [gaussian_filter(c, s) for s in scales for c in chans]
    return np.stack([*maps, np.ones(img.shape[:2])], axis=-1)


def path_features(maps: np.ndarray, paths: np.ndarray) -> np.ndarray:
    """Φ = Σ_i φ(p_i) Δs_i for paths, shape (n, T, 2) in table units → (n, n_features)."""
    h, w, f = maps.shape
    mid = 0.5 * (paths[:, 1:] + paths[:, :-1])
    ds = np.linalg.norm(np.diff(paths, axis=1), axis=-1)
    rows = (1.0 - mid[..., 1]) * h - 0.5
    cols = mid[..., 0] * w - 0.5
    coords = np.stack([rows.ravel(), cols.ravel()])
    phi = np.stack([map_coordinates(maps[..., k], coords, order=1, mode="nearest") for k in range(f)], -1)
    return (phi.reshape(*mid.shape[:2], f) * ds[..., None]).sum(1)


class MaxEntIRL:
    """One linear reward per user type; ``fit`` / ``predict_proba`` on :class:`SpecificationData`."""

    def __init__(self, cfg: IRLConfig | None = None) -> None:
        self.cfg = cfg or IRLConfig()
        g = np.linspace(self.cfg.z_low, self.cfg.z_high, self.cfg.grid)
        self.grid_z = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
        self.w: dict[str, np.ndarray] = {}
        self.tau: dict[str, float] = {}

    def _paths(self, z: np.ndarray) -> np.ndarray:
        return bezier_path(z, np.array(self.cfg.start), np.array(self.cfg.goal), self.cfg.n_points)

    def _scene_features(self, images: np.ndarray, scenes: np.ndarray) -> dict[int, np.ndarray]:
        grid_paths = self._paths(self.grid_z)
        return {int(i): path_features(feature_maps(images[i], self.cfg.scales), grid_paths) for i in scenes}

    def _log_prob(self, w: torch.Tensor, phi: torch.Tensor, grid_phi: torch.Tensor) -> torch.Tensor:
        return phi @ w - torch.logsumexp(grid_phi @ w, dim=-1)

    def fit(self, data: SpecificationData) -> MaxEntIRL:
        """Fit w_s per type on its valid demonstrations; pick τ_s on all of its demonstrations."""
        types = np.array(data.user_type)
        for t in sorted(set(data.user_type)):
            sel = types == t
            scenes = np.unique(data.scene[sel])
            grid = self._scene_features(data.images, scenes)
            maps = {i: feature_maps(data.images[i], self.cfg.scales) for i in scenes}
            phi = np.concatenate([path_features(maps[int(i)], self._paths(z[None]))
                                  for i, z in zip(data.scene[sel], data.z[sel])])
            gphi = np.stack([grid[int(i)] for i in data.scene[sel]])
            scale = np.abs(gphi).reshape(-1, gphi.shape[-1]).max(0) + 1e-9
            phi_t = torch.as_tensor(phi / scale, dtype=torch.float64)
            gphi_t = torch.as_tensor(gphi / scale, dtype=torch.float64)
            v = torch.as_tensor(data.valid[sel])
            w = torch.zeros(phi.shape[1], dtype=torch.float64, requires_grad=True)
            opt = torch.optim.Adam([w], lr=self.cfg.lr)
            for _ in range(self.cfg.steps):
                lp = self._log_prob(w, phi_t[v], gphi_t[v]) if v.any() else torch.zeros(1, dtype=torch.float64)
                loss = -lp.mean() + self.cfg.l2 * (w**2).sum()
                opt.zero_grad()
                loss.backward()
                opt.step()
            self.w[t] = w.detach().numpy() / scale
            with torch.no_grad():
                lp_all = self._log_prob(w, phi_t, gphi_t).numpy()
            self.tau[t] = _best_threshold(lp_all, data.valid[sel])
        return self

    def log_prob(self, images: np.ndarray, z: np.ndarray, scene: np.ndarray, user_type: str) -> np.ndarray:
        """log P(tr | I) under type ``user_type`` for control points z, shape (n, 2); returns (n,)."""
        if user_type not in self.w:
            raise InvalidInputError(f"unknown user type {user_type!r}; fitted types: {', '.join(self.w)}")
        w = self.w[user_type]
        out = np.empty(len(z))
        for i in np.unique(scene):
            sel = scene == i
            maps = feature_maps(images[i], self.cfg.scales)
            logz = _logsumexp(path_features(maps, self._paths(self.grid_z)) @ w)
            out[sel] = path_features(maps, self._paths(z[sel])) @ w - logz
        return out

    def predict_proba(self, images: np.ndarray, z: np.ndarray, user_type: str, scene: np.ndarray) -> np.ndarray:
        """A validity score in (0, 1): sigmoid(log P − τ_s); > 0.5 means predicted valid."""
        lp = self.log_prob(images, z, scene, user_type)
        return 1.0 / (1.0 + np.exp(-(lp - self.tau[user_type])))


def _logsumexp(x: np.ndarray) -> float:
    m = float(x.max())
    return m + float(np.log(np.exp(x - m).sum()))


def _best_threshold(score: np.ndarray, valid: np.ndarray) -> float:
    """Threshold on ``score`` with the best balanced accuracy for labels ``valid``."""
    cand = np.unique(score)
    if len(cand) == 1 or valid.all() or (~valid).all():
        return float(cand.min() - 1e-9) if valid.all() else float(cand.max() + 1e-9)
    mids = np.concatenate([[cand[0] - 1e-9], 0.5 * (cand[1:] + cand[:-1]), [cand[-1] + 1e-9]])
    pred = score[None] > mids[:, None]
    tpr = (pred & valid).sum(1) / max(valid.sum(), 1)
    tnr = (~pred & ~valid).sum(1) / max((~valid).sum(), 1)
    return float(mids[int(np.argmax(tpr + tnr))])
