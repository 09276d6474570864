"""A composer used as one skill of another composer (nested composition, AgentFlow's MetaOption).

The composed skill's activation is a sequence of its inner composer's decisions: at each, Eq. 10 picks an
inner skill, which runs one whole activation through its own lifecycle (``on_selected``, ``done`` before
acting, ``step``, β_ω) while the *outer* loop steps the environment — one inner activation at a time,
driven by the same :class:`~skillweave.compose.composer.ActivationRun` that ``run_activation`` uses.

Before every act the composed skill checks its own goal: its ``termination`` predicate holds (``SUCCESS``,
also before any inner skill ran — a zero-step activation; a running inner activation is interrupted and
recorded as such). Between inner activations it also ends when no inner skill applies (``FAILURE``) or the
inner composer's ``max_activations`` are spent (``TIMEOUT``). Its result carries every
inner activation (``info["inner"]``). For the outer composer it needs a ``dynamics`` model like any skill:
pass one, or learn one from its activations (``collect_activations`` runs it like any skill, then e.g.
``RetrievalModel(log[name], ...)``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from skillweave.compose.composer import ActivationRun, Composer, Cooldowns
from skillweave.core.interfaces import Dynamics
from skillweave.core.skill import Skill, SkillResult, SkillStatus
from skillweave.core.validation import InvalidInputError


class ComposedSkill(Skill):
    """An inner :class:`~skillweave.compose.Composer` as a :class:`~skillweave.core.Skill`.

    Args:
        composer: the inner composer (its skills, goal scorer, encoder and config: ``max_activations`` bounds
            the inner decisions of one activation, ``max_steps_per_activation`` each inner activation,
            ``fault_cooldown`` / ``fault_backoff`` / ``stall_cooldown`` / ``stall_penalty`` which inner skills
            sit out or are discounted, as in :meth:`Composer.run`).
        name: the skill's name in the outer library.
        can_start: I_ω on the shared state; default: some inner skill can start.
        termination: the composed skill's goal on the shared state (bool or probability ≥ 0.5 counts),
            checked before every act (it interrupts a running inner activation); default: none (it ends
            when no inner skill applies or the inner budget is spent).
        dynamics: D_ω over the *outer* composer's planning state.
        action_space: the environment's action space (informative: the inner skills' own spaces are the
            ones checked); default: the first inner skill's.

    ``observe`` returns the inner composer's planning state (the observation space is a Box of its size,
    fixed on the first observation). Run it through ``run_activation`` (the composer and
    ``collect_activations`` do): its inner decisions are taken in ``done``, before each act.
    """

    def __init__(
        self,
        composer: Composer,
        name: str,
        can_start: Callable[[Any], bool] | None = None,
        termination: Callable[[Any], float | bool] | None = None,
        dynamics: Dynamics | None = None,
        action_space: gym.Space | None = None,
    ) -> None:
        if not isinstance(composer, Composer):
            raise InvalidInputError(f"ComposedSkill {name!r} needs a Composer, got {type(composer).__name__}")
        space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float64)  # resized on the first observation
        super().__init__(name, space, action_space or composer.skills[0].action_space, dynamics)
        self.composer = composer
        self._can_start, self._termination = can_start, termination
        self._sized = False
        self._run: ActivationRun | None = None
        self._action: Any = None
        self._decisions = 0
        self._cooldown = Cooldowns(composer.config)
        self._start: np.ndarray | None = None  # planning state where the running inner activation began
        self._scores: dict[str, float | None] = {}
        self._inner: list[dict[str, Any]] = []

    # -- the skill contract --------------------------------------------------------------------------------
    def observe(self, shared_state: Any) -> np.ndarray:
        s = self.composer.encode(shared_state)
        if not self._sized:
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, s.shape, np.float64)
            self._sized = True
        return s

    def act(self, observation: Any) -> Any:
        raise NotImplementedError("a ComposedSkill acts through its inner skills; run it with run_activation")

    def can_start(self, shared_state: Any) -> bool:
        if self._can_start is not None:
            return bool(self._can_start(shared_state))
        return any(bool(s.can_start(shared_state)) for s in self.composer.skills)

    def termination(self, shared_state: Any) -> float:
        return 0.0  # the composed skill ends between inner activations, in done()

    def goal_reached(self, shared_state: Any) -> bool:
        """The ``termination`` predicate (False without one)."""
        return self._termination is not None and float(self._termination(shared_state)) >= 0.5

    # -- lifecycle -----------------------------------------------------------------------------------------
    def on_selected(self, shared_state: Any, rng: np.random.Generator) -> None:
        super().on_selected(shared_state, rng)
        self._run, self._action, self._decisions = None, None, 0
        self._cooldown, self._inner = Cooldowns(self.composer.config), []

    def done(self, shared_state: Any) -> bool:
        """Advance the inner composition to its next inner action; True when the composed skill ended."""
        if self._run is not None and not self._run.ended and self._run.ticks > 0:
            self._run.after_step(shared_state, False, False, {})  # the outer loop stepped the env
        if self._run is not None and not self._run.ended and self.goal_reached(shared_state):
            r = self._run.skill.result()  # the composed skill's own goal interrupts the running inner skill
            self._inner.append({"skill": self._run.skill.name, "status": "interrupted", "steps": r.steps,
                                "message": "the composed skill's termination holds"})
            self._run = None
            self.finish(SkillStatus.SUCCESS, f"goal reached after {len(self._inner)} inner activations")
            return True
        while True:
            if self._run is None or self._run.ended:
                if self._run is not None:
                    self._close_inner(shared_state)
                if self._between(shared_state):
                    return True
            assert self._run is not None
            acting, action = self._run.next_action(shared_state)
            if acting:
                self._action = action
                return False

    def step(self, shared_state: Any) -> Any:
        """The inner skill's action that ``done`` prepared (the inner skill checked its own spaces)."""
        if self._action is None:
            raise RuntimeError(f"ComposedSkill {self.name!r}: step() without done(); run it with run_activation")
        action, self._action = self._action, None
        self._steps += 1
        return action

    def result(self) -> SkillResult:
        res = super().result()
        inner = list(self._inner)
        if self._run is not None and not self._run.ended:  # interrupted by the outer loop (the episode ended)
            r = self._run.skill.result()
            inner.append({"skill": self._run.skill.name, "status": "interrupted", "steps": r.steps})
        res.info["inner"] = inner
        return res

    # -- between inner activations -------------------------------------------------------------------------
    def _between(self, shared_state: Any) -> bool:
        cfg = self.composer.config
        if self.goal_reached(shared_state):
            self.finish(SkillStatus.SUCCESS, f"goal reached after {len(self._inner)} inner activations")
            return True
        if self._decisions >= cfg.max_activations:
            self.finish(SkillStatus.TIMEOUT, f"inner activation budget {cfg.max_activations} spent")
            return True
        dec = self.composer.decide(shared_state, self.rng, self._cooldown.excluded())
        self._cooldown.discount(self.composer, dec)
        self._cooldown.decided()
        self._decisions += 1
        if dec.chosen is None:
            self.finish(SkillStatus.FAILURE, f"no applicable inner skill: {dec.errors or 'every initiation is false'}")
            return True
        skill = next(s for s in self.composer.skills if s.name == dec.chosen)
        self._start, self._scores = dec.state, dec.scores
        self._run = ActivationRun(skill, shared_state, self.rng, cfg.max_steps_per_activation)
        return False

    def _close_inner(self, shared_state: Any) -> None:
        """Record the inner activation that just ended and apply the inner config's fault / stall rules."""
        assert self._run is not None and self._start is not None
        name, r = self._run.skill.name, self._run.skill.result()
        self._inner.append({"skill": name, "status": r.status.value, "steps": r.steps, "message": r.message,
                            "scores": dict(self._scores)})
        if self._cooldown.tracks_progress:
            self._cooldown.check_progress(self.composer, name, self._start, self.composer.encode(shared_state))
        if r.status in (SkillStatus.FAILURE, SkillStatus.VIOLATION):
            self._cooldown.faulted(name)
        self._run = None
