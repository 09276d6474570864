"""Teleoperation with live LfII (Algorithm 1) on the 2-D navigation task, driven by a person's keys.

The person's held arrow keys are the demonstrator Π: a :class:`KeyboardDemonstrator` whose
:class:`HeldKeys` input reads them (8 directions, step 0.1 — the same quantised teleoperator the
reproduction simulates). Each control tick runs the body of ``record_demonstration`` for one step: π(o)
vs Π(o) alignment, the intervention controller, the env step. Finished episodes go through the
crash-safe :class:`EpisodeRecorder`; the :class:`TeleopStore` then updates the nodes and refits π on
D \\ D_I, so the next demonstration's interventions come from everything recorded so far. On start the
store reloads the dataset folder, so a killed server or closed tab loses no finished episode.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from skillweave.core.episode import ACTION, STATE
from skillweave.core.validation import InvalidInputError
from skillweave.data.recorder import EpisodeRecorder, load_episodes
from skillweave.envs.navigation2d import Navigation2DEnv, NavigationTask
from skillweave.interact.demonstrators import EIGHT_DIRECTIONS, KeyboardDemonstrator
from skillweave.interact.interventions import InterventionController, Strategy, fit_floor
from skillweave.interact.lfii import Demonstration, LfiiConfig, training_set
from skillweave.interact.nodes import NodeSet
from skillweave.interact.policy import GPPolicy
from skillweave.tasks.navigation2d import MAPS, lfii_config

from .render import MapView, png_data_url, render_frame

TASKS: tuple[str, ...] = ("navigation2d", "gear_assembly", "inspection", "inspection_moving")
DIRECTION_VECTORS = {"right": (1, 0), "left": (-1, 0), "up": (0, 1), "down": (0, -1)}
NO_ALIGNMENT = -1.0  # stored for steps where Δπ was undefined (window filling / π not consulted)
DEMO_ACTION = "demo_action"
INTERVENED = "intervened"
ALIGNMENT = "alignment"


def frame_message(*, task: str, seq: int, ack: int, image: str, state: dict[str, Any], steps: int, n_demos: int,
                  done: bool, success: bool, direction: list[float] | None, pushing: bool = False,
                  push: list[float] | None = None, alignment: float | None = None,
                  trigger_alignment: float | None = None, threshold: float = 0.0, strategy: str = "none",
                  lfii_on: bool = False, lfii_ready: bool = False, n_initial: int = 0,
                  interventions: int = 0) -> dict[str, Any]:
    """The ``frame`` message every teleop session streams; the LfII fields default to "no LfII on this page".

    ``ack`` is the last key message applied (the page times key → frame with it); ``image`` a PNG data URL;
    ``direction`` the commanded unit direction (2 or 3 values) or None while no key is held.
    """
    return {
        "type": "frame", "task": task, "seq": seq, "ack": ack, "image": image, "state": state, "steps": steps,
        "pushing": pushing, "push": push, "alignment": alignment, "trigger_alignment": trigger_alignment,
        "threshold": threshold, "strategy": strategy, "lfii_on": lfii_on, "lfii_ready": lfii_ready,
        "n_demos": n_demos, "n_initial": n_initial, "interventions": interventions, "done": done,
        "success": success, "direction": direction,
    }


def check_task(name: str) -> str:
    if name not in TASKS:
        raise InvalidInputError(f"unknown task {name!r}; this server has {', '.join(TASKS)}")
    return name


class HeldKeys:
    """:class:`~skillweave.interact.demonstrators.KeyInput` fed by the browser: the set of held directions."""

    def __init__(self) -> None:
        self.held: frozenset[str] = frozenset()

    def direction(self) -> int | None:
        """Index into EIGHT_DIRECTIONS of the held combination; None when nothing (or opposites) is held."""
        planar = [DIRECTION_VECTORS[k] for k in self.held if k in DIRECTION_VECTORS]  # raise/lower: not in 2-D
        v = np.sum(planar, axis=0) if planar else np.zeros(2)
        if not np.any(v):
            return None
        return round(float(np.arctan2(v[1], v[0])) / (np.pi / 4)) % 8

    def key(self, obs: np.ndarray, rng: np.random.Generator) -> int:
        k = self.direction()
        if k is None:
            raise InvalidInputError("no direction key is held")
        return k


@dataclass(frozen=True)
class TeleopConfig:
    """Args:
    control_hz: control (and frame) rate.
    step: key step length (the keyboard demonstrator's 0.1).
    lfii: Algorithm 1 settings — those of the LfII reproduction (``n_initial`` demonstrations without
        interventions, then conditional LfII).
    render_width: frame width in pixels.
    """

    control_hz: float = 20.0
    step: float = 0.1
    lfii: LfiiConfig = field(default_factory=lambda: replace(lfii_config(), n_demos=10**6))
    render_width: int = 512


def demonstration_from_episode(ep: Any) -> Demonstration:
    """Rebuild an LfII :class:`Demonstration` from a recorded episode (final state from its metadata)."""
    final = np.asarray(ep.metadata["final_state"], dtype=np.float64)[None]
    align = np.asarray(ep[ALIGNMENT], dtype=np.float64)
    return Demonstration(
        observations=np.concatenate([np.asarray(ep[STATE], np.float64), final]),
        demo_actions=np.asarray(ep[DEMO_ACTION], np.float64),
        executed=np.asarray(ep[ACTION], np.float64),
        intervened=np.asarray(ep[INTERVENED]).astype(bool),
        success=bool(ep.metadata.get("success", False)),
        alignment=np.where(align == NO_ALIGNMENT, np.nan, align),
    )


class TeleopStore:
    """Server-wide LfII state: the recorded demonstrations D, the nodes V and the policy π."""

    def __init__(self, data_dir: Path, config: TeleopConfig | None = None):
        self.config = config or TeleopConfig()
        self.data_dir = Path(data_dir)
        self.recorder = EpisodeRecorder(self.data_dir)
        self.task = NavigationTask()
        self.policy = GPPolicy(self.config.lfii.policy)
        self.demos: list[Demonstration] = []
        self.nodes: NodeSet | None = None
        self.fit_floor = 0.0
        # tabs run on their own worker threads but share D, V and π: writes and π queries take turns
        self.lock = threading.RLock()
        for ep in load_episodes(self.data_dir):
            if ep.metadata.get("task") == "navigation2d":
                self._learn(demonstration_from_episode(ep))

    def _learn(self, demo: Demonstration) -> None:
        """Algorithm 1, lines 14–16 for one more demonstration."""
        cfg = self.config.lfii
        self.demos.append(demo)
        node_obs = MAPS.node_state(demo.observations)
        if len(self.demos) == cfg.n_initial:
            self.nodes = NodeSet.from_demonstrations([MAPS.node_state(d.observations) for d in self.demos], cfg.nodes)
        elif self.nodes is not None:
            self.nodes.update(node_obs)
        if len(self.demos) >= cfg.n_initial:
            x, y = training_set(self.demos, MAPS)
            self.policy.fit(x, y)
            self.fit_floor = fit_floor(self.policy.predict(x), y)  # raises the trigger's e_r for a keyboard

    @property
    def lfii_ready(self) -> bool:
        """Interventions start after the initial demonstrations (Algorithm 1, line 1)."""
        return len(self.demos) >= self.config.lfii.n_initial and self.policy.fitted

    def add(self, demo: Demonstration, metadata: dict[str, Any]) -> Path:
        """Durably store a finished demonstration, then learn from it."""
        with self.lock:
            path = self._write(demo, metadata)
            self._learn(demo)
            return path

    def policy_action(self, policy_input: np.ndarray) -> np.ndarray:
        with self.lock:
            return self.policy.act(policy_input)

    def _write(self, demo: Demonstration, metadata: dict[str, Any]) -> Path:
        rec = self.recorder
        rec.start({**metadata, "task": "navigation2d"})
        for t in range(len(demo)):
            a = demo.alignment[t]
            rec.add({STATE: demo.observations[t], ACTION: demo.executed[t], DEMO_ACTION: demo.demo_actions[t],
                     INTERVENED: np.uint8(demo.intervened[t]), ALIGNMENT: NO_ALIGNMENT if np.isnan(a) else a})
        return rec.finish(success=demo.success, final_state=demo.observations[-1].tolist(),
                          n_pushed=int(demo.intervened.sum()))


class TeleopSession:
    """One browser tab's teleoperation: keys in, one env step per control tick, frames out."""

    name = "navigation2d"

    def __init__(self, store: TeleopStore, seed: int = 0):
        self.store = store
        self.cfg = store.config
        self.task = store.task
        self.view = MapView(self.task, self.cfg.render_width)
        self.env = Navigation2DEnv(self.task, max_steps=self.cfg.lfii.max_steps)
        self.keys = HeldKeys()
        self.demonstrator = KeyboardDemonstrator(self.keys, step=self.cfg.step)
        self.rng = np.random.default_rng(seed)
        self.lfii_on = True
        self.key_seq = -1  # last key message applied (frames echo it so the page can time key → frame)
        self.frame_seq = 0
        self._new_episode()

    def _new_episode(self, seed: int | None = None) -> None:
        seed = int(self.rng.integers(2**31)) if seed is None else int(seed)
        self.seed = seed
        self.obs, _ = self.env.reset(seed=seed)
        strategy = Strategy.CONDITIONAL_LFII if (self.lfii_on and self.store.lfii_ready) else Strategy.NONE
        self.controller = InterventionController(strategy, self.cfg.lfii.intervention, self.rng)
        self.controller.fit_floor = self.store.fit_floor
        self.observations: list[np.ndarray] = [self.obs]
        self.commands: list[np.ndarray] = []
        self.executed: list[np.ndarray] = []
        self.flags: list[bool] = []
        self.align: list[float] = []
        self.done = False
        self.success = False
        self.last_command: np.ndarray | None = None
        self.last_push: np.ndarray | None = None
        self.last_alignment = float("nan")
        self.trigger_alignment: float | None = None  # Δπ that started this episode's latest push

    # --- messages ---------------------------------------------------------------------------------
    def set_keys(self, held: list[str], seq: int) -> None:
        self.keys.held = frozenset(held)
        self.key_seq = seq

    def set_gripper(self, closed: bool, seq: int | None = None) -> None:
        raise InvalidInputError("the 2-D navigation task has no gripper")

    def close(self) -> None:
        """Nothing to release (the episode in progress is dropped, as on a closed tab)."""

    @property
    def n_demos(self) -> int:
        return len(self.store.demos)

    def set_lfii(self, on: bool) -> None:
        """Takes effect at the next episode (a demonstration is recorded under one strategy)."""
        self.lfii_on = bool(on)

    def reset(self, seed: int | None = None) -> None:
        """Discard the running episode and start a new one."""
        self._new_episode(seed)

    def finish(self) -> dict[str, Any]:
        """Store the running episode (if it has steps) and start a new one."""
        n = len(self.commands)
        info: dict[str, Any] = {"stored": False, "steps": n}
        if n:
            demo = Demonstration(
                observations=np.asarray(self.observations), demo_actions=np.asarray(self.commands),
                executed=np.asarray(self.executed), intervened=np.asarray(self.flags, dtype=bool),
                success=self.success, alignment=np.asarray(self.align, dtype=np.float64),
            )
            path = self.store.add(demo, {"seed": self.seed, "strategy": self.controller.strategy.value})
            info.update(stored=True, file=path.name, success=self.success, pushed=int(demo.intervened.sum()))
        self._new_episode()
        return info

    # --- the control loop ---------------------------------------------------------------------------
    def step(self) -> bool:
        """One control tick (Algorithm 1, lines 6–13 for one step). Returns whether the env stepped.

        The env only steps while a key is held or the robot is pushing: an idle person is not
        demonstrating, and zero commands would teach π to stand still.
        """
        if self.done or (self.keys.direction() is None and not self.controller.active):
            self.last_command, self.last_push = None, None
            return False
        if self.keys.direction() is None:
            demo_action = np.zeros(2)  # the person let go mid-push: the attractor still pulls
        else:
            demo_action = self.demonstrator.act(self.obs, self.rng)
        consult = self.controller.strategy is Strategy.CONDITIONAL_LFII
        pi_action = self.store.policy_action(MAPS.policy_input(self.obs[None])[0]) if consult else np.zeros(2)
        alignment = self.controller.alignment() if consult else float("nan")
        started = self.controller.n_interventions
        action, pushed = self.controller.step(pi_action, demo_action)
        self.obs, _, terminated, truncated, info = self.env.step(action)
        self.observations.append(self.obs)
        self.commands.append(demo_action)
        self.executed.append(action)
        self.flags.append(pushed)
        self.align.append(alignment)
        self.last_command = demo_action
        self.last_push = (action - demo_action) if pushed else None
        self.last_alignment = self.controller.alignment() if consult else float("nan")
        if self.controller.n_interventions > started:  # a push began: the window just judged is its trigger
            self.trigger_alignment = self.last_alignment
        if terminated or truncated:
            self.done = True
            self.success = bool(info.get("success", terminated))
        return True

    def frame(self) -> dict[str, Any]:
        """The frame message for the current state."""
        img = render_frame(self.task, self.view, self.obs[:2], int(self.obs[2]),
                           [o[:2] for o in self.observations[-300:]], self.last_command, self.last_push)
        self.frame_seq += 1
        a = self.last_alignment
        k = self.keys.direction()
        return frame_message(
            task=self.name, seq=self.frame_seq, ack=self.key_seq, image=png_data_url(img),
            state={"x": float(self.obs[0]), "y": float(self.obs[1]), "n_visited": int(self.obs[2])},
            steps=len(self.commands), n_demos=len(self.store.demos), done=self.done, success=self.success,
            direction=None if k is None else EIGHT_DIRECTIONS[k].tolist(),
            pushing=self.last_push is not None,
            push=None if self.last_push is None else [float(v) for v in self.last_push],
            alignment=None if np.isnan(a) else float(a), trigger_alignment=self.trigger_alignment,
            threshold=float(self.controller.threshold), strategy=self.controller.strategy.value,
            lfii_on=self.lfii_on, lfii_ready=self.store.lfii_ready, n_initial=self.cfg.lfii.n_initial,
            interventions=self.controller.n_interventions,
        )
