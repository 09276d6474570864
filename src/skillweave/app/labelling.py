"""Label trajectories for a user type (ch. 4): isolating queries and sampled paths → labels → refit.

A small synthetic tabletop set (a few scenes per user type, demonstrated by the simulated users) gives
the model something to start from; the person then labels paths in any scene for any user type. Each
scene's queue starts with its isolating queries (``specify.queries``: paths over one item type and clear
of the others) and continues with uniformly sampled control points. A label extends the
:class:`SpecificationData` and the model continues training on the extended set (warm start, a few
dozen steps: about a second on one core), so the validity map the page shows follows every answer.
The map colours each control point z_θ (a table position) by p(valid | scene, z_θ, user type) of the
path bent through it.
"""

from __future__ import annotations

import base64
import io
import json
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from PIL import Image

from skillweave.core.validation import InvalidInputError
from skillweave.specify.bezier import bezier_path
from skillweave.specify.demonstrators import USER_TYPES, check_user_type
from skillweave.specify.queries import QueryConfig, isolating_queries

if TYPE_CHECKING:  # the model pulls in torch (~2 s); it is imported in the fitting thread, not at server start
    from skillweave.specify.model import SpecificationData

LABELS_FILE = "labels.jsonl"


@dataclass(frozen=True)
class LabelConfig:
    """Args:
    scenes_per_type: synthetic starting scenes per user type; demos_per_scene: their demonstrations.
    initial_steps: first fit; refit_steps: warm-start steps after each label (kept small: seconds).
    map_grid: validity map resolution (control points per side).
    random_per_scene: sampled paths queued per scene after its isolating queries.
    """

    scenes_per_type: int = 2
    demos_per_scene: int = 6
    initial_steps: int = 300
    refit_steps: int = 40
    map_grid: int = 25
    random_per_scene: int = 6
    seed: int = 0


def png_b64(img: np.ndarray) -> str:
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


class LabelSession:
    """Scenes, the labelled data, the model and the queue of paths to ask about."""

    def __init__(self, data_dir: Path, config: LabelConfig | None = None):
        self.cfg = config or LabelConfig()
        self.data_dir = Path(data_dir)
        self.lock = threading.Lock()  # one fit at a time; state reads wait for a consistent model
        self.ready = False
        self.error: str | None = None
        self.user_type = "normal"
        self.scene = 0
        self.fit_seconds = 0.0
        self.n_labels = 0
        self._next_id = 0
        self._queues: dict[int, list[dict[str, Any]]] = {}
        self._thread: threading.Thread | None = None

    # --- set-up ----------------------------------------------------------------------------------
    def start(self) -> None:
        """Build the data and fit in a background thread (idempotent)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._setup, name="label-fit", daemon=True)
            self._thread.start()

    def wait(self, timeout: float | None = None) -> bool:
        if self._thread is not None:
            self._thread.join(timeout)
        return self.ready

    def _setup(self) -> None:
        try:
            import torch

            from skillweave.specify.model import SpecificationConfig, SpecificationModel
            from skillweave.specify.tabletop import make_split

            torch.set_num_threads(1)  # the server's event loop shares the cores
            rng = np.random.default_rng(self.cfg.seed)
            split = make_split(rng, self.cfg.scenes_per_type, self.cfg.demos_per_scene, "train")
            self.scenes, self.images = split.scenes, split.images
            self.data = split.all()
            self.data = self._replay_labels(self.data)
            self.model = SpecificationModel(SpecificationConfig(user_types=USER_TYPES, steps=self.cfg.initial_steps,
                                                                scene_batch=6, augment=False, seed=self.cfg.seed))
            self.rng = np.random.default_rng(self.cfg.seed + 1)
            t0 = time.perf_counter()
            self.model.fit(self.data)
            self.fit_seconds = time.perf_counter() - t0
            self.ready = True
        except Exception as e:  # shown in the page; the server keeps serving the other pages
            self.error = f"{type(e).__name__}: {e}"

    def _replay_labels(self, data: SpecificationData) -> SpecificationData:
        """Labels from earlier sessions (same synthetic scenes: same seed) extend the data again."""
        p = self.data_dir / LABELS_FILE
        if not p.is_file():
            return data
        rows = []
        for line in p.read_text().splitlines():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                continue  # a torn last line from a crash
        rows = [r for r in rows if 0 <= r["scene"] < len(self.images) and r["user_type"] in USER_TYPES]
        self.n_labels = len(rows)
        if not rows:
            return data
        return data.extend([r["scene"] for r in rows], np.array([r["z"] for r in rows]),
                           [r["valid"] for r in rows], [r["user_type"] for r in rows])

    # --- queries ---------------------------------------------------------------------------------
    def _queue(self, scene: int) -> list[dict[str, Any]]:
        q = self._queues.get(scene)
        if not q:
            iso = isolating_queries(self.scenes, self.rng, QueryConfig(), which=[scene])
            items: list[tuple[np.ndarray, str]] = [
                (z, f"isolating query: over the {o}, clear of the rest") for z, o in zip(iso.z, iso.item)]
            sampled = self.rng.uniform(0.0, 1.0, size=(self.cfg.random_per_scene, 2))
            items += [(z, "sampled path") for z in sampled]
            q = []
            for z, kind in items:
                q.append({"id": self._next_id, "z": [float(z[0]), float(z[1])], "kind": kind})
                self._next_id += 1
            self._queues[scene] = q
        return q

    def draw(self, z: list[float]) -> None:
        """Put the person's own path (control point ``z``) first in the current scene's queue."""
        self._check_ready()
        with self.lock:
            q = self._queue(self.scene)
            q.insert(0, {"id": self._next_id, "z": [float(z[0]), float(z[1])], "kind": "your path"})
            self._next_id += 1

    def configure(self, user_type: str | None, scene: int | None) -> None:
        self._check_ready()
        if user_type is not None:
            check_user_type(user_type)
        if scene is not None and not 0 <= scene < len(self.scenes):
            raise InvalidInputError(f"scene must be in 0..{len(self.scenes) - 1}, got {scene}")
        with self.lock:  # not while a label is being added for the current type and scene
            if user_type is not None:
                self.user_type = user_type
            if scene is not None:
                self.scene = scene

    def _check_ready(self) -> None:
        if self.error:
            raise InvalidInputError(f"the specification model failed to start: {self.error}")
        if not self.ready:
            raise InvalidInputError("the specification model is still fitting; try again in a few seconds")

    def label(self, query_id: int, valid: bool) -> None:
        """Record the person's label for a queued path, extend the data, refit (warm start)."""
        self._check_ready()
        with self.lock:
            q = self._queue(self.scene)
            match = [x for x in q if x["id"] == query_id]
            if not match:
                raise InvalidInputError(f"query {query_id} is not pending in scene {self.scene}")
            item = match[0]
            row = {"scene": self.scene, "z": item["z"], "valid": bool(valid), "user_type": self.user_type,
                   "kind": item["kind"]}
            with open(self.data_dir / LABELS_FILE, "a") as f:  # stored before the refit: a crash keeps it
                f.write(json.dumps(row) + "\n")
                f.flush()
                os.fsync(f.fileno())
            self.data = self.data.extend([self.scene], np.array([item["z"]]), [valid], [self.user_type])
            q.remove(item)
            self.n_labels += 1
            t0 = time.perf_counter()
            self.model.fit(self.data, steps=self.cfg.refit_steps)
            self.fit_seconds = time.perf_counter() - t0

    # --- view ------------------------------------------------------------------------------------
    def validity_map(self) -> np.ndarray:
        """p(valid) on a map_grid² lattice of control points over the table, rows top (y = 1) to bottom."""
        g = self.cfg.map_grid
        c = (np.arange(g) + 0.5) / g
        gx, gy = np.meshgrid(c, c[::-1])
        z = np.stack([gx.ravel(), gy.ravel()], 1)
        return self.model.predict_proba(self.images[self.scene], z, self.user_type).reshape(g, g)

    def state(self) -> dict[str, Any]:
        if self.error:
            return {"ready": False, "error": self.error}
        if not self.ready:
            return {"ready": False}
        with self.lock:
            q = self._queue(self.scene)
            pm = self.validity_map()
            query = None
            if q:
                item = q[0]
                sc = self.scenes[self.scene]
                path = bezier_path(np.array(item["z"]), sc.start, sc.goal, 40)
                p = float(self.model.predict_proba(self.images[self.scene], np.array([item["z"]]), self.user_type)[0])
                query = {**item, "path": path.round(4).tolist(), "p_valid": p}
            counts = {t: int(sum(u == t for u in self.data.user_type)) for t in USER_TYPES}
            return {
                "ready": True,
                "user_type": self.user_type,
                "user_types": list(USER_TYPES),
                "scene": self.scene,
                "n_scenes": len(self.scenes),
                "image": png_b64(self.images[self.scene]),
                "map": pm.round(4).tolist(),
                "query": query,
                "n_labels": self.n_labels,
                "n_examples": len(self.data.z),
                "examples_per_type": counts,
                "fit_seconds": round(self.fit_seconds, 3),
            }
