"""The synthetic tabletop data set of §4.7.1: per user type, training scenes and novel-item test scenes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skillweave.specify.bezier import fit_control_points
from skillweave.specify.demonstrators import USER_TYPES, DemonstratorConfig, demonstrate
from skillweave.specify.model import SpecificationData
from skillweave.specify.scenes import GOAL, START, Scene, random_scene, render


@dataclass
class TabletopSplit:
    """Scenes and demonstrations of one split.

    Attributes:
        scenes: list of n_scenes scenes; ``images`` array, shape (n_scenes, 100, 100, 3).
        user_type: the type that demonstrated in each scene (length n_scenes).
        trajectories: per scene, a list of point sequences, shape (T_i, 2); ``z`` per scene, shape (m, 2).
        valid: per scene, bool array, shape (m,).
    """

    scenes: list[Scene]
    images: np.ndarray
    user_type: list[str]
    trajectories: list[list[np.ndarray]]
    z: list[np.ndarray]
    valid: list[np.ndarray]

    def subset(self, per_scene: int, rng: np.random.Generator) -> SpecificationData:
        """``per_scene`` random demonstrations of every scene as fitting data."""
        scene, z, v, types = [], [], [], []
        for i in range(len(self.scenes)):
            idx = rng.permutation(len(self.z[i]))[:per_scene]
            scene += [i] * len(idx)
            z.append(self.z[i][idx])
            v.append(self.valid[i][idx])
            types += [self.user_type[i]] * len(idx)
        return SpecificationData(self.images, np.array(scene), np.concatenate(z), np.concatenate(v), types)

    def all(self) -> SpecificationData:
        return self.subset(10**9, np.random.default_rng(0))


def make_split(rng: np.random.Generator, n_scenes: int, n_traj: int, appearance: str,
               user_types: tuple[str, ...] = USER_TYPES, cfg: DemonstratorConfig | None = None) -> TabletopSplit:
    """``n_scenes`` scenes per user type, each with ``n_traj`` demonstrations of that type."""
    cfg = cfg or DemonstratorConfig()
    scenes, types, trs, zs, vs = [], [], [], [], []
    for t in user_types:
        made = 0
        while made < n_scenes:
            sc = random_scene(rng, appearance)
            tr, v = demonstrate(sc, t, n_traj, rng, cfg)
            if len(tr) < n_traj:  # this scene cannot show both classes for this type
                continue
            scenes.append(sc)
            types.append(t)
            trs.append(tr)
            zs.append(fit_control_points(tr, START, GOAL))
            vs.append(v)
            made += 1
    images = np.stack([render(s) for s in scenes])
    return TabletopSplit(scenes, images, types, trs, zs, vs)
