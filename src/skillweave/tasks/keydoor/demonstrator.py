"""A scripted demonstrator for KeyDoor: the task skills in order, with a human's occasional detours.

It runs the library's own task skills (go to the key, pick it, go to the door, open it, go to the goal),
and with probability ``detour`` replaces a navigation step by a random move, so demonstrations differ in
length and path like a person's would. Each demonstration is an :class:`~skillweave.core.episode.Episode`
of state frames plus the index of the skill that acts from each frame, and its skill sequence.
"""

from __future__ import annotations

import numpy as np

from skillweave.core.episode import Episode
from skillweave.core.validation import InvalidInputError
from skillweave.tasks.keydoor.env import MOVES, STATE_KEY, KeyDoorEnv
from skillweave.tasks.keydoor.library import TASK_SEQUENCE, NavigateSkill, make_library

SKILL_KEY = "skill"  # per-frame index into TASK_SEQUENCE of the skill acting from that frame


def demonstrate(env: KeyDoorEnv, seed: int, rng: np.random.Generator, detour: float = 0.1,
                max_steps: int = 200) -> Episode:
    """One full-task demonstration from ``env.reset(seed=seed)``.

    Returns:
        an episode with ``"observation.state"`` (T, 11) float32 and ``"skill"`` (T,) int64 (the last
        frame repeats the last skill); metadata ``seed``, ``skills`` (the sequence it ran; a navigation
        skill whose target is already reached is skipped), ``success``.

    Raises:
        InvalidInputError: the goal was not reached within ``max_steps`` (it always is for detour < 1).
    """
    library = {s.name: s for s in make_library(env)}
    obs, _ = env.reset(seed=seed)
    frames, labels = [obs[STATE_KEY]], []
    sequence: list[str] = []
    success = False
    for k, name in enumerate(TASK_SEQUENCE):
        skill = library[name]
        if isinstance(skill, NavigateSkill) and skill.applies(obs) and skill.target(obs) == skill.agent(obs):
            continue  # already there (e.g. the key lies in front of the door)
        if not skill.can_start(obs):
            raise InvalidInputError(f"demonstration seed {seed}: {name} cannot start at step {len(labels)}")
        skill.on_selected(obs, rng)
        sequence.append(name)
        while True:
            if isinstance(skill, NavigateSkill) and rng.random() < detour:
                action = int(rng.choice(list(MOVES)))
            else:
                action = skill.step(obs)
            obs, _, success, _, _ = env.step(action)
            frames.append(obs[STATE_KEY])
            labels.append(k)
            if success or skill.termination(obs) >= 1.0 or len(labels) >= max_steps:
                break
        if success or len(labels) >= max_steps:
            break
    if not success:
        raise InvalidInputError(f"demonstration seed {seed} did not reach the goal in {max_steps} steps")
    labels.append(labels[-1])
    return Episode(
        {STATE_KEY: np.stack(frames), SKILL_KEY: np.asarray(labels, np.int64)},
        {"seed": seed, "skills": sequence, "success": success},
    )


def demonstrations(seeds: list[int], rng: np.random.Generator, detour: float = 0.1) -> list[Episode]:
    """One demonstration per layout seed, on a fresh environment."""
    env = KeyDoorEnv()
    return [demonstrate(env, s, rng, detour) for s in seeds]
