"""The hierarchical controller π_Ω of thesis §3.3.2 (Eq. 10).

    π_Ω(ω | s_t) = argmax_ω E[ 1_{I_ω}(s_t) · G(D_ω^n(s_t)) ]

At each decision every skill whose initiation set holds is rolled forward n steps by its own dynamics
model (S samples), the predicted states are scored by the goal scorer in one batched call, and the skill
with the highest expected score runs in the environment until its termination β_ω fires (or a step cap).
Lookahead is for prediction; execution runs the chosen skill to its own end.

**One meaning of horizon.** ``ComposerConfig.horizon`` is the n of D^n: a step model (``MLPDynamics``)
is rolled n steps of its skill; an outcome model (``MLPOutcomeModel``, ``RetrievalModel``) predicts where
the *activation* ends, whatever its length, and returns n-step paths ending there, so either kind is
scored on its last state. ``ComposerConfig.lookahead`` is a different thing: the number of *skills*
looked ahead. With lookahead L > 1 the value of a skill is the expected best value of the states its
activation ends in, recursively over L skills (Eq. 10 is L = 1): V_0(s) = G(s),
V_j(s) = max(G(s), max_ω' E[V_{j-1}(end_ω'(s))]) over the skills applicable at s (an
:class:`~skillweave.dynamics.initiation.InitiationModel` on planning states, when given) other than the
one that just ran. A choice whose consequences show two skills later (a grasp that dooms the insert) is
then scored by those consequences.
"""

from __future__ import annotations

import abc
import logging
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import gymnasium as gym
import numpy as np

from skillweave.compose.trace import DecisionRecord, Outcome, Trace
from skillweave.core.interfaces import BatchableDynamics, GoalScorer, OutcomeStatus, StateEncoder
from skillweave.core.process import blas_libraries
from skillweave.core.skill import Skill, SkillStatus, _as_space_sample
from skillweave.core.validation import InvalidInputError, SkillSpaceError

log = logging.getLogger(__name__)


class NoApplicableSkillError(RuntimeError):
    """No skill's initiation set holds in the current state (and the config says to raise)."""


@dataclass(frozen=True)
class ComposerConfig:
    """Settings of π_Ω.

    Args:
        horizon: n, lookahead steps of each skill's dynamics (thesis: 10).
        n_samples: S, samples per skill for the expectation in Eq. 10.
        max_activations: activation budget per episode.
        max_steps_per_activation: step cap for one activation of a skill.
        no_applicable: ``"error"`` raises :class:`NoApplicableSkillError`; ``"stop"`` ends the episode.
        tie_tolerance: scores within this of the best count as tied; ties go to the skill listed first.
        fault_cooldown: after a skill raises or yields NaN, it is left out of the next this many
            decisions (``None``: for the rest of the episode).
        fault_backoff: after the j-th fault of the same skill in an episode it sits out
            ``fault_cooldown * fault_backoff ** (j - 1)`` decisions (1.0: a constant cooldown), so a skill
            that keeps failing is tried less and less often without being banned for good.
        lookahead: L, skills looked ahead (1: greedy Eq. 10; see the module docstring).
        lookahead_samples: samples per skill at every level below the first (the first uses n_samples).
        lookahead_discount: γ per activation inside the lookahead, V_j(s) = max(G(s), γ E[V_{j-1}(end)]):
            of two plans reaching the same score the shorter wins, so a skill that fails and has to be
            recovered from costs what the extra activation costs (1.0: no discount).
        stall_cooldown: after an activation that raised the goal score by no more than ``stall_tolerance``,
            the skill sits out this many decisions (``None``: never), so a skill that stopped making progress
            is not re-selected indefinitely.
        stall_tolerance: the least rise of G over an activation that counts as progress.
        stall_penalty: progress-aware selection (``None``: off). An activation that did not raise the episode's
            best goal score so far by more than ``stall_tolerance`` marks its end state as a *plateau*; at every
            later decision a skill's score drops by this much per plateau state within ``stall_radius`` of its
            predicted end (mean over the samples) and per such activation of the *same* skill that started
            within ``stall_radius`` of the current state, until the episode sets a new best (then the memory
            clears). So a skill that just made no progress from here is not re-selected indefinitely (even where
            its outcome model mispredicts the end), and neither is any other way back onto the plateau;
            nothing is excluded outright.
        stall_radius: Euclidean radius in planning-state units within which a predicted end counts as a
            plateau state.
        inference_threads: torch and BLAS threads while deciding (``None``: leave them). One thread keeps a
            decision's latency independent of other load on the machine and its result independent of the
            machine's core count (measured in ``benchmarks/bench_composer.py``; see :class:`inference_threads`).
    """

    horizon: int = 10
    n_samples: int = 16
    max_activations: int = 50
    max_steps_per_activation: int = 200
    no_applicable: Literal["error", "stop"] = "error"
    tie_tolerance: float = 1e-9
    fault_cooldown: int | None = 1
    fault_backoff: float = 1.0
    lookahead: int = 1
    lookahead_samples: int = 4
    lookahead_discount: float = 1.0
    stall_cooldown: int | None = None
    stall_tolerance: float = 0.0
    stall_penalty: float | None = None
    stall_radius: float = 1e-6
    inference_threads: int | None = 1

    def __post_init__(self) -> None:
        if self.lookahead < 1 or self.lookahead_samples < 1:
            raise ValueError(f"ComposerConfig.lookahead and lookahead_samples must be >= 1, got "
                             f"{self.lookahead}, {self.lookahead_samples}")
        if self.fault_backoff < 1.0:
            raise ValueError(f"ComposerConfig.fault_backoff must be >= 1, got {self.fault_backoff}")
        for name in ("horizon", "n_samples", "max_activations", "max_steps_per_activation"):
            if getattr(self, name) < 1:
                raise ValueError(f"ComposerConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.no_applicable not in ("error", "stop"):
            raise ValueError(f"ComposerConfig.no_applicable must be 'error' or 'stop', got {self.no_applicable!r}")


@dataclass
class Decision:
    """Result of :meth:`Composer.decide` for one state."""

    chosen: str | None
    scores: dict[str, float | None]
    predicted: dict[str, np.ndarray]  # name -> (n_samples, n_steps, d)
    applicable: dict[str, bool]
    errors: dict[str, str] = field(default_factory=dict)
    state: np.ndarray | None = None
    greedy_scores: dict[str, float | None] = field(default_factory=dict)  # E[G(end)] when lookahead > 1
    failure: dict[str, float] = field(default_factory=dict)  # predicted P(failure), outcome models only
    seconds: float = 0.0
    plan: Any = None  # the planner's PlanResult (best sequence, node count) when a planner selects


class Composer:
    """Sequences a library of diverse skills by n-step lookahead with a goal scorer (Eq. 10).

    Args:
        skills: the library; names must be unique. Each needs a ``dynamics`` model over planning states.
        scorer: the goal scorer G over planning states.
        encoder: maps environment observations to planning states.
        config: see :class:`ComposerConfig`.
        initiation: initiation sets on planning states for the levels of a lookahead below the first (an
            :class:`~skillweave.dynamics.initiation.InitiationModel`: ``applicable(states, names)``);
            ``None``: every skill counts as applicable there.
        planner: a selection rule over skill *sequences* (:mod:`skillweave.compose.planning`: beam search,
            MCTS); ``None``: Eq. 10 (or its exhaustive ``lookahead``). It receives the first level as Eq. 10
            predicted and scored it and replaces each first skill's score with its best plan's value.
    """

    def __init__(
        self,
        skills: Sequence[Skill],
        scorer: GoalScorer,
        encoder: StateEncoder,
        config: ComposerConfig | None = None,
        initiation: Any | None = None,
        planner: Any | None = None,
    ) -> None:
        if not skills:
            raise InvalidInputError("a composer needs at least one skill")
        names = [s.name for s in skills]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise InvalidInputError(f"skill names must be unique; repeated: {sorted(dup)}")
        for s in skills:
            if not isinstance(s, Skill):
                raise InvalidInputError(f"{s!r} is not a skillweave Skill")
            if s.dynamics is None or not hasattr(s.dynamics, "sample"):
                raise InvalidInputError(f"skill {s.name!r} has no dynamics model (needs .sample(...))")
        if not hasattr(scorer, "score"):
            raise InvalidInputError("the goal scorer needs a .score(states) method")
        self.skills = list(skills)
        self.scorer = scorer
        self.encoder = encoder
        self.config = config or ComposerConfig()
        self.initiation = initiation
        if planner is not None and (self.config.lookahead > 1 or not hasattr(planner, "plan")):
            raise InvalidInputError("a planner needs a .plan(...) method and replaces ComposerConfig.lookahead; "
                                    f"got planner {type(planner).__name__} with lookahead {self.config.lookahead}")
        self.planner = planner

    # -- validation -------------------------------------------------------------------------------------
    def check_skills(self, observation: Any) -> None:
        """Check every skill's ``observe`` against its declared observation space on a real observation."""
        for s in self.skills:
            try:
                obs = s.observe(observation)
            except Exception as e:  # a broken observe is a configuration error, not a runtime fault
                raise SkillSpaceError(
                    f"skill {s.name!r}: observe() failed on the environment's observation: {e}"
                ) from e
            if not s.observation_space.contains(_as_space_sample(obs, s.observation_space)):
                shape = getattr(np.asarray(obs), "shape", None) if not isinstance(obs, dict) else "dict"
                raise SkillSpaceError(
                    f"skill {s.name!r}: observe() returns {shape}, which is not in its observation_space "
                    f"{s.observation_space}; make observe() map the shared state into the declared space"
                )

    def encode(self, observation: Any) -> np.ndarray:
        """Planning state of an observation, checked for NaNs."""
        s = np.asarray(self.encoder.encode(observation), dtype=np.float64).reshape(-1)
        if not np.isfinite(s).all():
            raise InvalidInputError(
                f"the planning state has non-finite values at indices {np.flatnonzero(~np.isfinite(s)).tolist()}; "
                "check the environment observation and the state encoder"
            )
        return s

    # -- Eq. 10 -----------------------------------------------------------------------------------------
    def decide(
        self,
        observation: Any,
        rng: np.random.Generator,
        exclude: set[str] | frozenset[str] = frozenset(),
    ) -> Decision:
        """Score every applicable skill's n-step future and pick the argmax (Eq. 10, or its lookahead)."""
        t0 = time.perf_counter()
        if _threads_differ(self.config.inference_threads):
            with inference_threads(self.config.inference_threads):
                dec = self._decide(observation, rng, exclude)
        else:
            dec = self._decide(observation, rng, exclude)
        dec.seconds = time.perf_counter() - t0
        return dec

    def _decide(self, observation: Any, rng: np.random.Generator, exclude: set[str] | frozenset[str]) -> Decision:
        cfg = self.config
        state = self.encode(observation)
        applicable: dict[str, bool] = {}
        errors: dict[str, str] = {}
        for s in self.skills:
            if s.name in exclude:
                applicable[s.name] = False
                errors[s.name] = "excluded after a fault"
                continue
            try:
                applicable[s.name] = bool(s.can_start(observation))
            except Exception as e:
                applicable[s.name] = False
                errors[s.name] = f"can_start raised {type(e).__name__}: {e}"
        active = [s for s in self.skills if applicable[s.name]]
        predicted = self._predict(active, state, rng, errors)

        scores: dict[str, float | None] = {s.name: None for s in self.skills}
        if predicted:
            names = list(predicted)
            finals = np.concatenate([predicted[n][:, -1, :] for n in names], axis=0)
            raw = np.asarray(self.scorer.score(finals), dtype=np.float64).reshape(len(names), cfg.n_samples)
            finite = np.isfinite(raw).all(axis=1).tolist()
            if cfg.n_samples == 1:  # the mean of one value is that value
                means = raw[:, 0].tolist()
            elif all(finite):  # a row's mean over axis 1 equals that row's own mean(), bit for bit
                means = raw.mean(axis=1).tolist()
            else:  # (no inf - inf warnings from rows that are dropped anyway)
                means = [float(r.mean()) if f else 0.0 for r, f in zip(raw, finite)]
            for i, n in enumerate(names):
                if not finite[i]:
                    errors[n] = "goal scorer returned NaN for its predicted states"
                    continue
                scores[n] = means[i]
        failure = self._failure(active, state)
        greedy: dict[str, float | None] = {}
        plan = None
        if self.planner is not None and predicted:
            greedy = dict(scores)
            roots = {n: predicted[n][:, -1, :] for n in predicted if scores[n] is not None}
            usable = [s for s in self.skills if s.name not in exclude]
            plan = self.planner.plan(self, state, roots, usable, rng, {n: scores[n] for n in roots})
            scores.update(plan.scores)
        elif cfg.lookahead > 1 and predicted:
            greedy = dict(scores)
            names = [n for n in predicted if scores[n] is not None]
            by_name = {s.name: s for s in self.skills}
            ends = np.stack([predicted[n][:, -1, :] for n in names])  # (A, S, d)
            last = np.array([self.skills.index(by_name[n]) for n in names])
            usable = [s for s in self.skills if s.name not in exclude]
            vals = cfg.lookahead_discount * self._value(ends.reshape(-1, ends.shape[-1]),
                                                        np.repeat(last, cfg.n_samples), usable, cfg.lookahead - 1, rng)
            for n, row in zip(names, vals.reshape(len(names), cfg.n_samples)):
                scores[n] = float(row.mean())
        chosen = self._argmax(scores)
        return Decision(chosen, scores, predicted, applicable, errors, state, greedy, failure, plan=plan)

    def _failure(self, active: list[Skill], state: np.ndarray) -> dict[str, float]:
        out = {}
        for s in active:
            fn = getattr(s.dynamics, "status_probs", None)
            if fn is not None:
                try:
                    out[s.name] = float(fn(state[None])[0, int(OutcomeStatus.FAILURE)])
                except Exception as e:  # a diagnostic only: never let it stop a decision
                    log.debug("status_probs of %s failed: %s", s.name, e)
        return out

    def _value(self, states: np.ndarray, last: np.ndarray, skills: list[Skill], depth: int,
               rng: np.random.Generator) -> np.ndarray:
        """V_depth of planning states (N, d), each just reached by skill index ``last`` (N,) → (N,).

        V_0 = G; V_j(s) = max(G(s), max over applicable skills ω ≠ last of γ mean_S V_{j-1}(end_ω(s))).
        All skills and samples of one level are predicted and scored in batched calls.
        """
        g = np.asarray(self.scorer.score(states), np.float64).reshape(-1)
        g = np.where(np.isfinite(g), g, -np.inf)
        if depth == 0 or not skills:
            return g
        s2 = self.config.lookahead_samples
        names = [s.name for s in skills]
        ok = np.ones((len(states), len(skills)), bool)
        if self.initiation is not None:
            ok = np.asarray(self.initiation.applicable(states, names), bool)
        idx = np.array([self.skills.index(s) for s in skills])
        ok &= idx[None, :] != last[:, None]
        ends = self._sample_ends(skills, states, s2, rng)  # name -> (N, s2, d) or missing
        best = g.copy()
        cand, rows, cols = [], [], []
        for j, s in enumerate(skills):
            if s.name not in ends:
                continue
            r = np.flatnonzero(ok[:, j])
            if len(r):
                cand.append(ends[s.name][r].reshape(-1, states.shape[1]))
                rows.append(r)
                cols.append(np.full(len(r) * s2, idx[j]))
        if not cand:
            return best
        sub = self.config.lookahead_discount * self._value(np.concatenate(cand), np.concatenate(cols), skills,
                                                           depth - 1, rng)
        o = 0
        for r in rows:
            v = sub[o : o + len(r) * s2].reshape(len(r), s2).mean(1)
            o += len(r) * s2
            best[r] = np.maximum(best[r], v)
        return best

    def _sample_ends(self, skills: list[Skill], states: np.ndarray, n: int,
                     rng: np.random.Generator) -> dict[str, np.ndarray]:
        """Where each skill's activation ends from every state: name -> (N, n, d) (see :func:`sample_ends`)."""
        return sample_ends(skills, states, n, rng, self.config.horizon)

    def _predict(
        self, active: list[Skill], state: np.ndarray, rng: np.random.Generator, errors: dict[str, str]
    ) -> dict[str, np.ndarray]:
        cfg = self.config
        states = state[None, :]
        out: dict[str, np.ndarray] = {}
        groups: dict[Any, list[Skill]] = defaultdict(list)
        singles: list[Skill] = []
        for s in active:
            if _is_batchable(s.dynamics):
                groups[(type(s.dynamics), s.dynamics.batch_key)].append(s)
            else:
                singles.append(s)
        for (cls, _), members in groups.items():
            if len(members) == 1:
                singles.extend(members)
                continue
            try:
                preds = cls.sample_many([m.dynamics for m in members], states, cfg.horizon, cfg.n_samples, rng)
                for m, p in zip(members, np.asarray(preds)):
                    out[m.name] = p[0]
            except Exception as e:
                log.warning("batched dynamics failed (%s); falling back to per-skill sampling", e)
                singles.extend(members)
        for s in singles:
            try:
                out[s.name] = np.asarray(s.dynamics.sample(states, cfg.horizon, cfg.n_samples, rng))[0]
            except Exception as e:
                errors[s.name] = f"dynamics raised {type(e).__name__}: {e}"
        d = state.shape[0]
        for name in list(out):
            p = out[name]
            if p.shape != (cfg.n_samples, cfg.horizon, d):
                raise InvalidInputError(
                    f"skill {name!r}: dynamics.sample returned per-state shape {p.shape}, expected "
                    f"(n_samples={cfg.n_samples}, n_steps={cfg.horizon}, d={d}); the dynamics must predict "
                    "planning states of the encoder's dimension"
                )
            if not np.isfinite(p).all():
                errors[name] = "dynamics predicted NaN/inf states"
                del out[name]
        return out

    def _argmax(self, scores: dict[str, float | None]) -> str | None:
        valid = [(n, v) for n, v in scores.items() if v is not None]
        if not valid:
            return None
        best = max(v for _, v in valid)
        # Deterministic tie rule: the first skill in library order among those within tolerance.
        for n, v in valid:
            if v >= best - self.config.tie_tolerance:
                return n
        return None  # unreachable

    # -- execution --------------------------------------------------------------------------------------
    def run(
        self,
        env: gym.Env,
        seed: int | None = None,
        options: dict[str, Any] | None = None,
        observer: Callable[[Decision, gym.Env, Any, int], None] | None = None,
    ) -> Trace:
        """Compose skills in ``env`` from a reset until the goal, a failure, or the activation budget.

        Success rule: the episode succeeded only if the environment terminated with a truthy
        ``info["success"]``. A termination without that key is ``stop_reason="environment terminated
        (success unknown)"`` and ``success=False``: an environment that ends on failure must not read as
        goal reached.

        Faults that end the episode (the scorer or ``env.step`` raises, a NaN/inf observation, no
        applicable skill with ``no_applicable="error"``, ...) are raised, but the trace so far is kept:
        it is attached to the exception as ``exc.trace``, with ``stop_reason`` ``"fault: ..."`` and a
        ``faults`` entry of status ``"error"`` naming the decision (and skill, when one was running).

        ``observer(decision, env, observation, k)`` is called after every decision, before the chosen skill
        runs (the selection diagnostic probes true futures there); it must leave ``env`` as it found it.
        """
        rng = np.random.default_rng(seed)
        obs, _ = env.reset(seed=seed, options=options)
        self.check_skills(obs)
        trace = Trace(skills=[s.name for s in self.skills], seed=seed)
        cfg = self.config
        by_name = {s.name: s for s in self.skills}
        cooldown = Cooldowns(cfg)
        k = 0
        try:
            for k in range(cfg.max_activations):
                exclude = cooldown.excluded()
                dec = self.decide(obs, rng, exclude)
                cooldown.discount(self, dec)
                mean, std = _end_stats(dec.predicted)
                record = DecisionRecord(
                    index=k,
                    state=dec.state.tolist(),
                    applicable=dec.applicable,
                    scores=dec.scores,
                    predicted=mean,
                    predicted_std=std,
                    chosen=dec.chosen,
                    errors=dec.errors,
                    greedy_scores=dec.greedy_scores,
                    predicted_failure=dec.failure,
                    decide_ms=1000.0 * dec.seconds,
                )
                trace.decisions.append(record)
                if observer is not None and dec.chosen is not None:
                    observer(dec, env, obs, k)
                cooldown.decided()
                if dec.chosen is None:
                    why = dec.errors or "every initiation set is false"
                    msg = f"no applicable skill at decision {k} (state {dec.state.tolist()}): {why}"
                    if cfg.no_applicable == "error":
                        raise NoApplicableSkillError(msg)
                    trace.stop_reason = "no applicable skill"
                    log.info(msg)
                    return trace
                skill = by_name[dec.chosen]
                obs, reward, terminated, truncated, info = run_activation(
                    skill, env, obs, rng, cfg.max_steps_per_activation
                )
                res = skill.result()
                after = self.encode(obs)
                record.outcome = Outcome(
                    status=res.status.value,
                    steps=res.steps,
                    state_after=after.tolist(),
                    reward=reward,
                    message=res.message,
                )
                if cooldown.tracks_progress and res.status is not SkillStatus.RUNNING:
                    record.outcome.score_after = cooldown.check_progress(self, skill.name, dec.state, after)
                if res.status in (SkillStatus.FAILURE, SkillStatus.VIOLATION):
                    trace.faults.append({"decision": k, "skill": skill.name, "status": res.status.value,
                                         "message": res.message})
                    log.warning("skill %r ended with %s at decision %d: %s; re-selecting without it",
                                skill.name, res.status.value, k, res.message)
                    cooldown.faulted(skill.name)
                if terminated:
                    trace.success = bool(info.get("success", False))
                    if "success" not in info:
                        trace.stop_reason = "environment terminated (success unknown)"
                    else:
                        trace.stop_reason = "goal reached" if trace.success else "environment terminated (failure)"
                    return trace
                if truncated:
                    trace.stop_reason = "environment truncated"
                    return trace
            trace.stop_reason = "activation budget spent"
            return trace
        except Exception as e:
            last = trace.decisions[-1] if trace.decisions else None
            # Decision k was recorded but has no outcome: its skill was running when the fault hit.
            running = last.chosen if last is not None and last.index == k and last.outcome is None else None
            trace.stop_reason = f"fault: {type(e).__name__}: {e}"
            trace.faults.append({"decision": k, "skill": running, "status": "error",
                                 "message": f"{type(e).__name__}: {e}"})
            e.trace = trace  # type: ignore[attr-defined]
            e.add_note(f"skillweave: the composer trace up to this fault ({len(trace.decisions)} decisions) "
                       "is attached as exc.trace")
            raise


class Cooldowns:
    """Which skills sit out the next decisions of an episode (``ComposerConfig.fault_cooldown`` /
    ``fault_backoff`` after faults, ``stall_cooldown`` after activations without progress). One instance per
    episode of :meth:`Composer.run`, or per activation of a :class:`~skillweave.compose.nested.ComposedSkill`.
    """

    def __init__(self, config: ComposerConfig) -> None:
        self.config = config
        self.left: dict[str, int] = {}
        self.n_faults: dict[str, int] = defaultdict(int)
        self.plateau: list[np.ndarray] = []  # ends of activations without a new best G since the last one
        self.stalled_from: list[tuple[str, np.ndarray]] = []  # (skill, start) of those activations
        self.best = -np.inf  # the episode's best G so far (with stall_penalty)

    def excluded(self) -> set[str]:
        """The skills left out of the next decision."""
        return {n for n, c in self.left.items() if c > 0}

    def decided(self) -> None:
        """A decision was taken: every cooldown runs down by one."""
        for n in list(self.left):
            self.left[n] -= 1

    def faulted(self, name: str) -> None:
        """``name`` ended with a failure or violation: it sits out, longer after each repeated fault."""
        cfg = self.config
        self.n_faults[name] += 1
        if cfg.fault_cooldown is None:
            self.left[name] = 10**9
        else:
            self.left[name] = round(cfg.fault_cooldown * cfg.fault_backoff ** (self.n_faults[name] - 1))

    @property
    def tracks_progress(self) -> bool:
        """Whether activations are scored for progress (``stall_cooldown`` or ``stall_penalty`` is set)."""
        return self.config.stall_cooldown is not None or self.config.stall_penalty is not None

    def check_progress(self, composer: Composer, name: str, before: np.ndarray, after: np.ndarray) -> float:
        """Score the planning states before and after ``name``'s activation: a rise of no more than
        ``stall_tolerance`` over G(before) sets its stall cooldown; one of no more than that over the episode's
        best G so far marks the state after as a plateau for ``stall_penalty`` (a new best clears them).
        Returns G(after). (Call only when :attr:`tracks_progress`.)"""
        cfg = self.config
        with inference_threads(cfg.inference_threads):
            g = np.asarray(composer.scorer.score(np.stack([before, after])), np.float64).reshape(-1)
        if cfg.stall_cooldown is not None and g[1] - g[0] <= cfg.stall_tolerance:
            self.left[name] = max(self.left.get(name, 0), cfg.stall_cooldown)
        if cfg.stall_penalty is not None:
            best = max(self.best, float(g[0]))
            if g[1] - best > cfg.stall_tolerance:
                self.plateau.clear()
                self.stalled_from.clear()
            else:
                self.plateau.append(np.asarray(after, np.float64))
                self.stalled_from.append((name, np.asarray(before, np.float64)))
            self.best = max(best, float(g[1]))
        return float(g[1])

    def discount(self, composer: Composer, decision: Decision) -> None:
        """Lower the scores of skills predicted to end on a plateau state (``stall_penalty``) and re-take the
        argmax, in place."""
        if not self.plateau:
            return
        cfg = self.config
        assert cfg.stall_penalty is not None
        marks = np.stack(self.plateau)  # (M, d)
        here = decision.state
        for n, pred in decision.predicted.items():
            if decision.scores.get(n) is None:
                continue
            ends = pred[:, -1, :]  # (S, d)
            near = np.linalg.norm(ends[:, None, :] - marks[None], axis=-1) <= cfg.stall_radius  # (S, M)
            # the same skill already stalled from here: exact, whatever the outcome model predicts
            again = sum(m == n and here is not None and np.linalg.norm(here - s) <= cfg.stall_radius
                        for m, s in self.stalled_from)
            hits = float(near.sum(1).mean()) + again
            decision.scores[n] = decision.scores[n] - cfg.stall_penalty * hits  # type: ignore[operator]
        decision.chosen = composer._argmax(decision.scores)


def sample_ends(skills: Sequence[Skill], states: np.ndarray, n: int, rng: np.random.Generator,
                horizon: int) -> dict[str, np.ndarray]:
    """Where each skill's activation ends from every state (N, d): name -> (N, n, d), skills whose models
    share a batch key sampled in one ``sample_outcome_many`` call. A failed activation ends where the failure
    left the world, so its value is that state's (the skill is not re-run there). A model that raises or
    predicts NaN is left out (it only loses that branch of a lookahead); step models are rolled ``horizon``
    steps. Shared by the composer's lookahead and :mod:`skillweave.compose.planning`."""
    out: dict[str, np.ndarray] = {}
    groups: dict[Any, list[Skill]] = defaultdict(list)
    for s in skills:
        many = getattr(type(s.dynamics), "sample_outcome_many", None)
        if many is not None and _is_batchable(s.dynamics):
            groups[(type(s.dynamics), s.dynamics.batch_key)].append(s)
        else:
            groups[id(s)].append(s)
    for members in groups.values():
        try:
            dyn = members[0].dynamics
            if hasattr(type(dyn), "sample_outcome_many") and len(members) > 1:
                res = type(dyn).sample_outcome_many([m.dynamics for m in members], states, n, rng)
                ends = [r.end for r in res]
            elif hasattr(dyn, "sample_outcome"):
                ends = [dyn.sample_outcome(states, n, rng).end]
            else:
                ends = [np.asarray(dyn.sample(states, horizon, n, rng))[:, :, -1]]
            for m, e in zip(members, ends):
                if np.isfinite(e).all():
                    out[m.name] = np.asarray(e, np.float64)
        except Exception as e:  # a model that fails inside the lookahead only loses that branch
            log.debug("lookahead sampling failed for %s: %s", [m.name for m in members], e)
    return out


def _end_stats(predicted: dict[str, np.ndarray]) -> tuple[dict[str, list[float]], dict[str, list[float]]]:
    """Per skill, the mean and spread of its predicted end states (what a DecisionRecord keeps). With one
    sample the mean is that sample and the spread 0.0 exactly (the predictions are finite), as NumPy gives."""
    mean: dict[str, list[float]] = {}
    std: dict[str, list[float]] = {}
    for n, p in predicted.items():
        end = p[:, -1, :]
        if end.shape[0] == 1 and end.dtype.kind == "f":  # (integer predictions: NumPy's mean makes floats)
            mean[n] = end[0].tolist()
            std[n] = [0.0] * end.shape[1]
        else:
            mean[n] = end.mean(axis=0).tolist()
            std[n] = end.std(axis=0).tolist()
    return mean, std


_BATCHABLE_ATTRS: tuple[str, ...] | None = None


def _is_batchable(dyn: Any) -> bool:
    """``isinstance(dyn, BatchableDynamics)`` (a runtime protocol) without typing's per-call attribute scan:
    the same rule, every protocol member present and its callables not None, on a member list read once."""
    global _BATCHABLE_ATTRS
    if _BATCHABLE_ATTRS is None:
        from typing import _get_protocol_attrs  # type: ignore[attr-defined]

        _BATCHABLE_ATTRS = tuple(sorted(_get_protocol_attrs(BatchableDynamics)))
    if all(hasattr(dyn, attr) and (not callable(getattr(BatchableDynamics, attr, None))
                                   or getattr(dyn, attr) is not None) for attr in _BATCHABLE_ATTRS):
        return True
    # What typing's check does next: ABCMeta's (cached) nominal and registered-subclass check.
    return bool(abc.ABCMeta.__instancecheck__(BatchableDynamics, dyn))


def _threads_differ(n: int | None) -> bool:
    """Whether :class:`inference_threads` would change anything: torch imported with another count, or a
    BLAS library (NumPy's OpenBLAS) running another count."""
    if n is None:
        return False
    torch = sys.modules.get("torch")
    if torch is not None and torch.get_num_threads() != n:
        return True
    return any(lib.get_num_threads() != n for lib in blas_libraries())


class inference_threads:
    """Within the block torch (if imported) and the BLAS libraries NumPy calls use ``n`` threads; ``None``
    leaves them as they are.

    BLAS matters as much as torch: OpenBLAS splits a product as small as one outcome-model layer
    (1 × 64 @ 64 × 606 per member) over its default one-thread-per-core, and under load elsewhere that
    product waits for the busy core (``benchmarks/bench_composer.py``). How it is split also changes the
    float sums, so with a fixed count a decision is the same whatever the machine's core count."""

    def __init__(self, n: int | None) -> None:
        self.n = n
        self._torch: int | None = None
        self._blas: list[tuple[Any, int]] = []

    def __enter__(self) -> None:
        if self.n is None:
            return
        torch = sys.modules.get("torch")
        if torch is not None and torch.get_num_threads() != self.n:
            self._torch = torch.get_num_threads()
            torch.set_num_threads(self.n)
        for lib in blas_libraries():
            k = lib.get_num_threads()
            if k != self.n:
                self._blas.append((lib, k))
                lib.set_num_threads(self.n)

    def __exit__(self, *_: Any) -> None:
        if self._torch is not None:
            sys.modules["torch"].set_num_threads(self._torch)
            self._torch = None
        for lib, k in self._blas:
            lib.set_num_threads(k)
        self._blas = []


class ActivationRun:
    """One activation of ``skill`` (AgentFlow lifecycle), advanced one control tick at a time.

    :func:`run_activation` loops over it with ``env.step``; a :class:`~skillweave.compose.nested.ComposedSkill`
    drives its inner skills' activations with it while the outer loop steps the env, so an activation has
    one implementation. Per tick: :meth:`next_action` (step cap, ``done`` before acting, ``step``), the
    environment step, then :meth:`after_step` (the skill ended itself, the episode ended, β_ω).
    """

    def __init__(self, skill: Skill, obs: Any, rng: np.random.Generator, max_steps: int) -> None:
        self.skill, self.rng, self.max_steps = skill, rng, max_steps
        self.ticks = 0
        self.ended = False
        # A skill that keeps the base result() reports its status in ``_status``: read it without building a
        # SkillResult (a dict copy) every tick; one that overrides result() (a shield) is asked each time.
        self._base_result = type(skill).result is Skill.result
        skill.on_selected(obs, rng)

    def _status(self) -> SkillStatus:
        return self.skill._status if self._base_result else self.skill.result().status

    def next_action(self, obs: Any) -> tuple[bool, Any]:
        """``(True, action)`` to execute, or ``(False, None)`` when the activation ended before acting."""
        if self.ticks >= self.max_steps:
            self.skill.finish(SkillStatus.TIMEOUT, f"step cap {self.max_steps} reached")
            return self._end()
        try:
            # termination checked before acting: a skill may end without a step (no fault is logged)
            if self.skill.done(obs):
                if self._status() is SkillStatus.RUNNING:
                    self.skill.finish(SkillStatus.SUCCESS, "done before acting")
                return self._end()
        except Exception as e:
            self.skill.finish(SkillStatus.FAILURE, f"done raised {type(e).__name__}: {e}")
            return self._end()
        try:
            action = self.skill.step(obs)
        except Exception as e:  # a faulty skill is recorded; the composer carries on without it
            self.skill.finish(SkillStatus.FAILURE, f"{type(e).__name__}: {e}")
            return self._end()
        self.ticks += 1
        return True, action

    def after_step(self, obs: Any, terminated: bool, truncated: bool, info: dict[str, Any]) -> bool:
        """Account for one environment step; returns whether the activation ended."""
        skill = self.skill
        if self._status() is not SkillStatus.RUNNING:
            return self._end_here()
        if terminated or truncated:
            # Success only on a truthy info["success"]; an episode that ends without it is not a success.
            if "success" not in info:
                skill.finish(SkillStatus.FAILURE, "environment episode ended (success unknown: no info['success'])")
            elif info["success"]:
                skill.finish(SkillStatus.SUCCESS, "environment episode ended")
            else:
                skill.finish(SkillStatus.FAILURE, "environment episode ended (failure)")
            return self._end_here()
        try:
            p = skill.pterm(obs)
        except Exception as e:
            skill.finish(SkillStatus.FAILURE, f"termination raised {type(e).__name__}: {e}")
            return self._end_here()
        hit = self.rng.random() < p  # drawn whatever the skill did, so the stream does not depend on it
        if self._status() is not SkillStatus.RUNNING:  # the skill ended itself in termination (its own cap)
            return self._end_here()
        if hit:
            skill.finish(SkillStatus.SUCCESS)
            return self._end_here()
        return False

    def _end(self) -> tuple[bool, Any]:
        self.ended = True
        return False, None

    def _end_here(self) -> bool:
        self.ended = True
        return True


def run_activation(
    skill: Skill, env: gym.Env, obs: Any, rng: np.random.Generator, max_steps: int
) -> tuple[Any, float, bool, bool, dict[str, Any]]:
    """Run one activation of ``skill`` (AgentFlow lifecycle) from ``obs``.

    Before every act ``skill.done(obs)`` may end the activation (``SUCCESS``, unless the skill finished
    itself otherwise) with no further step: a skill selected where its goal already holds takes 0 steps.
    Then it steps until β_ω fires (checked after each act), the skill ends itself, the environment ends, or
    ``max_steps``; a skill that raises or produces a NaN/inf action ends with ``FAILURE`` and the reason in
    its result. An episode that ends counts as the skill's ``SUCCESS`` only with a truthy
    ``info["success"]``. If ``env.step`` raises, the skill is finished with ``FAILURE`` and the exception
    propagates. Returns the last ``(obs, summed reward, terminated, truncated, info)``; read the outcome
    from ``skill.result()``.
    """
    run = ActivationRun(skill, obs, rng, max_steps)
    total = 0.0
    terminated = truncated = False
    info: dict[str, Any] = {}
    while True:
        acting, action = run.next_action(obs)
        if not acting:
            break
        try:
            obs, r, terminated, truncated, info = env.step(action)
        except Exception as e:  # the environment is broken, not the skill: end the activation and re-raise
            skill.finish(SkillStatus.FAILURE, f"env.step raised {type(e).__name__}: {e}")
            raise
        total += float(r)
        if run.after_step(obs, terminated, truncated, info):
            break
    return obs, total, terminated, truncated, info
