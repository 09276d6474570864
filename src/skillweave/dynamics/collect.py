"""Rollout collection: run each skill from states reached by the demonstrations and by other skills, and hand
back per-skill :class:`~skillweave.dynamics.activations.Activations` plus the decision points that an
:class:`~skillweave.dynamics.initiation.InitiationModel` learns from.

The exploration schedule follows a demonstrated skill sequence where it has one and, with probability
``epsilon`` at every decision (and always once the sequence is used up or its next skill cannot start),
runs a uniformly random applicable skill instead — so every skill is recorded from the states other skills
leave behind, including the consequences of a choice two skills later.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from skillweave.compose.composer import run_activation
from skillweave.core.episode import STATE, Episode
from skillweave.core.interfaces import StateEncoder
from skillweave.core.skill import Skill
from skillweave.core.validation import InvalidInputError
from skillweave.dynamics.activations import Activations, outcome_status
from skillweave.dynamics.initiation import InitiationData


@dataclass(frozen=True)
class ExplorationSchedule:
    """Which skill runs at each decision of a collection episode.

    Args:
        epsilon: probability of a uniformly random applicable skill instead of the sequence's next one.
        max_activations: activations per episode.
        sequences: demonstrated skill-name sequences; episode i follows ``sequences[i % len]``.
            ``None``: every choice is random.
    """

    epsilon: float = 0.3
    max_activations: int = 10
    sequences: tuple[tuple[str, ...], ...] | None = None

    def __post_init__(self) -> None:
        if not 0.0 <= self.epsilon <= 1.0:
            raise ValueError(f"ExplorationSchedule.epsilon must be in [0, 1], got {self.epsilon}")
        if self.max_activations < 1:
            raise ValueError(f"ExplorationSchedule.max_activations must be >= 1, got {self.max_activations}")


class _StateTap:
    """Env pass-through that appends the planning state after every step (for the activation's path)."""

    def __init__(self, env: Any, encoder: StateEncoder, path: list[np.ndarray]) -> None:
        self.env, self.encoder, self.path = env, encoder, path
        self.unwrapped = getattr(env, "unwrapped", env)

    def step(self, action: Any) -> Any:
        out = self.env.step(action)
        self.path.append(np.asarray(self.encoder.encode(out[0]), np.float64).reshape(-1))
        return out


def collect_activations(
    env: Any,
    skills: Sequence[Skill],
    encoder: StateEncoder,
    seeds: Iterable[int],
    schedule: ExplorationSchedule | None = None,
    max_steps_per_activation: int = 200,
    recorder: Any | None = None,
) -> tuple[dict[str, Activations], InitiationData]:
    """Collect activations of every skill in ``env`` (a Gymnasium env) under ``schedule``.

    Args:
        seeds: one collection episode per reset seed (the seed also drives the schedule's choices).
        recorder: an :class:`~skillweave.data.EpisodeRecorder`; each episode is stored crash-safely as
            frames ``observation.state`` (the planning state) and ``skill.index`` (the running skill, -1 at
            the final frame), with the activation boundaries and statuses in its metadata.

    Returns:
        per-skill activations (skills never run are absent) and every decision point visited.
    """
    sched = schedule or ExplorationSchedule()
    names = [s.name for s in skills]
    if len(set(names)) != len(names):
        raise InvalidInputError(f"skill names must be unique, got {names}")
    unknown = {n for seq in sched.sequences or () for n in seq} - set(names)
    if unknown:
        raise InvalidInputError(f"ExplorationSchedule.sequences name unknown skills {sorted(unknown)}")
    paths: dict[str, list[np.ndarray]] = {n: [] for n in names}
    status: dict[str, list[int]] = {n: [] for n in names}
    src: dict[str, list[int]] = {n: [] for n in names}
    points, flags = [], []
    for e, seed in enumerate(seeds):
        # a stream of its own: default_rng(seed) would replay the env's reset draws (Gymnasium seeds its
        # np_random the same way), tying the first choice to the start state
        rng = np.random.default_rng((int(seed), 0x5EED))
        obs, _ = env.reset(seed=int(seed))
        seq = list(sched.sequences[e % len(sched.sequences)]) if sched.sequences else []
        pos = 0
        frames: list[tuple[np.ndarray, int]] = []
        bounds: list[dict[str, Any]] = []
        for _ in range(sched.max_activations):
            s = np.asarray(encoder.encode(obs), np.float64).reshape(-1)
            ok = np.array([bool(sk.can_start(obs)) for sk in skills])
            points.append(s)
            flags.append(ok)
            if not ok.any():
                break
            follow = pos < len(seq) and ok[names.index(seq[pos])] and rng.random() >= sched.epsilon
            j = names.index(seq[pos]) if follow else int(rng.choice(np.flatnonzero(ok)))
            pos += 1
            path = [s]
            obs, _, terminated, truncated, _ = run_activation(skills[j], _StateTap(env, encoder, path), obs, rng,
                                                              max_steps_per_activation)
            res = skills[j].result()
            code = int(outcome_status(res.status))
            paths[names[j]].append(np.stack(path))
            status[names[j]].append(code)
            src[names[j]].append(int(seed))
            bounds.append({"skill": names[j], "start": len(frames), "steps": len(path) - 1, "status": code})
            frames += [(p, j) for p in path[:-1]]
            if terminated or truncated:
                break
        if recorder is not None:
            final = np.asarray(encoder.encode(obs), np.float64).reshape(-1)
            recorder.start({"seed": int(seed), "skills": names, "activations": bounds})
            for p, j in [*frames, (final, -1)]:
                recorder.add({"observation.state": p, "skill.index": np.int64(j)})
            recorder.finish()
    log = {n: Activations(paths[n], np.array(status[n], np.int64), np.array(src[n], np.int64))
           for n in names if paths[n]}
    d = len(points[0]) if points else 0
    return log, InitiationData(np.array(points).reshape(-1, d), np.array(flags).reshape(-1, len(names)), names)


def run_sequence(
    env: Any,
    skills: Sequence[Skill],
    sequence: Sequence[str],
    encoder: StateEncoder,
    seed: int,
    max_steps_per_activation: int = 200,
) -> Episode:
    """One demonstration by a scripted skill sequence: reset with ``seed``, run the named skills in order
    (each through its lifecycle), and return the episode.

    The episode has the frames :func:`collect_activations` records: ``observation.state`` (T + 1, d), the
    planning state before every step and the final one, and ``skill.index`` (T + 1,), the running skill
    (-1 at the final frame); its metadata holds the seed, the activations and ``success`` (the env's
    ``info["success"]`` when it terminated). Feed a set of them to ``GoalScoreEstimator.fit``.
    """
    by_name = {s.name: s for s in skills}
    unknown = [n for n in sequence if n not in by_name]
    if unknown:
        raise InvalidInputError(f"run_sequence: unknown skills {unknown}; the library has {sorted(by_name)}")
    names = [s.name for s in skills]
    rng = np.random.default_rng((int(seed), 0x5EED))
    obs, _ = env.reset(seed=int(seed))
    states: list[np.ndarray] = [np.asarray(encoder.encode(obs), np.float64).reshape(-1)]
    index: list[int] = []
    acts: list[dict[str, Any]] = []
    success = False
    for name in sequence:
        path = [states[-1]]
        obs, _, terminated, truncated, info = run_activation(by_name[name], _StateTap(env, encoder, path), obs, rng,
                                                             max_steps_per_activation)
        res = by_name[name].result()
        acts.append({"skill": name, "steps": len(path) - 1, "status": res.status.value})
        states += path[1:]
        index += [names.index(name)] * (len(path) - 1)
        if terminated or truncated:
            success = bool(terminated and info.get("success", False))
            break
    return Episode({STATE: np.stack(states), "skill.index": np.array([*index, -1], np.int64)},
                   {"seed": int(seed), "skills": names, "activations": acts, "success": success})
