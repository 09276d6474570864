"""Learned skill-outcome models (multi-time option models, Sutton, Precup & Singh 1999): from the planning
state where a skill starts, the joint distribution of where its activation ends, how it ends (success /
failure / timeout) and how long it takes.

p(status, end, duration | start) = p(status | start) · p(end, duration | status, start): the end is a
K-component mixture *per status*, so how an activation ends and where it ends stay tied (a failed pick ends
with the part still on the table). Component k has a diagonal Gaussian over the change of the continuous
dimensions, a Gaussian over log(1 + duration), Bernoulli variables for the binary dimensions and a softmax
for each categorical one (:class:`~skillweave.core.interfaces.StateSpec`). A
Gaussian step model rolled n steps smears a 0 → 1 flag into 0.5s; here the flag's end value is a
Bernoulli draw.

An ensemble of M members, each trained on its own bootstrap weighting of the activations, gives the
epistemic spread (:meth:`MLPOutcomeModel.epistemic`). Training uses torch on stacked member weights;
inference is NumPy float32 and, through ``sample_many``, batches the members of several skills' models in
one matmul per layer — a composer decision stays well under a millisecond.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import operator
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from skillweave.core.interfaces import OutcomeSample, StateSpec
from skillweave.core.validation import InvalidInputError
from skillweave.dynamics.activations import Activations, spec_from_json
from skillweave.dynamics.stacking import stacked
from skillweave.networks.checkpoint import Checkpoint, Checkpointable, CheckpointData
from skillweave.networks.training import TrainReport, train_minibatch

N_STATUS = 3
# σ ≥ 0.018 (in units of the deltas' std, or of log steps): near-deterministic targets keep finite gradients
LOG_STD_MIN, LOG_STD_MAX = -4.0, 2.0


@dataclass(frozen=True)
class OutcomeConfig:
    """Architecture and training of :class:`MLPOutcomeModel`.

    Args:
        hidden / n_layers: width and depth of each member's tanh MLP.
        n_mixtures: K components of the joint outcome mixture.
        ensemble: M members (bootstrap-weighted); their disagreement is the epistemic spread.
        epochs / batch_size / lr / weight_decay: Adam settings.
        min_updates: at least this many gradient steps whatever the data size (more epochs when a skill has
            few activations: with 100 activations and batch 128 one epoch is one step, and 300 epochs left
            never-failing skills predicted to fail 10-15 % of the time).
        seed: initialisation, bootstrap and shuffling seed.
    """

    hidden: int = 64
    n_layers: int = 2
    n_mixtures: int = 3
    ensemble: int = 3
    epochs: int = 300
    batch_size: int = 128
    lr: float = 1e-3
    weight_decay: float = 1e-6
    min_updates: int = 1000
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("hidden", "n_layers", "n_mixtures", "ensemble", "epochs", "batch_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"OutcomeConfig.{name} must be >= 1, got {getattr(self, name)}")


class _Layout:
    """Where each quantity sits in the network's input and output vectors."""

    def __init__(self, spec: StateSpec, k: int) -> None:
        self.spec, self.k = spec, k
        self.cont = np.array(spec.continuous, np.int64)
        self.bin = np.array(spec.binary, np.int64)
        self.cat = sorted(spec.categorical.items())
        self.n_in = len(self.cont) + len(self.bin) + sum(n for _, n in self.cat)
        dc, db, nc = len(self.cont), len(self.bin), sum(n for _, n in self.cat)
        # status logits, then per status and component: weight logit, continuous mean + log σ,
        # log-duration mean + log σ, binary logits, categorical logits
        self.per = 1 + 2 * dc + 2 + db + nc
        self.n_out = N_STATUS + N_STATUS * k * self.per
        o = np.cumsum([0, 1, dc, dc, 1, 1, db, nc])
        self.sl = {name: slice(o[i], o[i + 1]) for i, name in enumerate(("w", "mu", "ls", "dmu", "dls", "bin", "cat"))}

    def features(self, states: np.ndarray) -> np.ndarray:
        """(B, d) planning states → (B, n_in) network inputs (categorical dims one-hot)."""
        parts = [states[:, self.cont], states[:, self.bin]]
        for i, n in self.cat:
            code = np.clip(np.rint(states[:, i]), 0, n - 1).astype(np.int64)
            parts.append(np.eye(n, dtype=states.dtype)[code])
        return np.concatenate(parts, 1)


class MLPOutcomeModel(Checkpointable, kind="MLPOutcomeModel"):
    """Outcome model of one skill over d-dim planning states with mixed (continuous/binary/categorical) dims.

    Implements the :class:`~skillweave.core.interfaces.OutcomeModel` and ``BatchableDynamics`` contracts.

    Args:
        spec: which planning-state dimensions are binary or categorical.
        config: see :class:`OutcomeConfig`.
    """

    def __init__(self, spec: StateSpec, config: OutcomeConfig | None = None) -> None:
        self.spec, self.config = spec, config or OutcomeConfig()
        self.layout = _Layout(spec, self.config.n_mixtures)
        c, lay = self.config, self.layout
        rng = np.random.default_rng(c.seed)
        sizes = [lay.n_in] + [c.hidden] * c.n_layers + [lay.n_out]
        self.weights = [(rng.standard_normal((c.ensemble, a, b)) / math.sqrt(a)).astype(np.float32)
                        for a, b in itertools.pairwise(sizes)]
        self.biases = [np.zeros((c.ensemble, 1, b), np.float32) for b in sizes[1:]]
        n_c = len(lay.cont)
        self.in_mean = np.zeros(lay.n_in, np.float32)
        self.in_std = np.ones(lay.n_in, np.float32)
        self.delta_mean = np.zeros(n_c, np.float32)
        self.delta_scale = np.ones(n_c, np.float32)
        self.report: TrainReport | None = None
        self._status_memo: tuple[_StatusMemo, int, list[np.ndarray]] | None = None  # see _forward_many
        self._batch_key: tuple[Any, Any, Any] = (None, None, None)

    # -- inference ---------------------------------------------------------------------------------------
    @property
    def batch_key(self) -> Any:
        spec, c, key = self._batch_key
        if spec is not self.spec or c is not self.config:  # both frozen: the key changes only if one is replaced
            spec, c = self.spec, self.config
            key = ("outcome", repr(spec.to_json()), c.hidden, c.n_layers, c.n_mixtures, c.ensemble)
            self._batch_key = (spec, c, key)
        return key

    def _check_states(self, states: np.ndarray) -> np.ndarray:
        s = np.asarray(states, np.float64)
        if s.ndim != 2 or s.shape[1] != self.spec.dim:
            raise InvalidInputError(f"outcome model states must have shape (B, {self.spec.dim}), got {s.shape}")
        return s

    def _arrays(self) -> list[np.ndarray]:
        """What inference reads, in :func:`~skillweave.dynamics.stacking.stacked` order."""
        return [*self.weights, *self.biases, self.in_mean, self.in_std, self.delta_mean, self.delta_scale]

    @staticmethod
    def _forward_many(models: Sequence[MLPOutcomeModel], states: np.ndarray) -> np.ndarray:
        """All members of all models on the same float64 states: (B, d) → (n_models, M, B, n_out).

        The stacked weights are cached (:mod:`~skillweave.dynamics.stacking`); each model keeps its members'
        status logits of the last call, which :meth:`status_probs` on the same states reuses.
        """
        m0 = models[0]
        n_l = len(m0.weights)
        arr = stacked("outcome", models, MLPOutcomeModel._arrays)
        in_mean, in_std = arr[2 * n_l], arr[2 * n_l + 1]  # (n_models, n_in)
        x = m0.layout.features(states).astype(np.float32)
        xs = (x[None] - in_mean[:, None]) / in_std[:, None]  # (n_models, B, n_in)
        h = np.broadcast_to(xs[:, None], (len(models), m0.config.ensemble, *xs.shape[1:]))
        for i in range(n_l):
            h = np.matmul(h, arr[i])  # (n_models, M, B, a) @ (n_models, M, a, b)
            h += arr[n_l + i]
            if i < n_l - 1:
                np.tanh(h, out=h)
        memo = _StatusMemo((states.shape, states.tobytes()), h[..., :N_STATUS].copy())
        for i, m in enumerate(models):
            m._status_memo = (memo, i, m._arrays())
        return h

    def _params(self, out: Any) -> dict[str, Any]:
        """Network output (..., n_out) → ``status`` (..., 3) and per-status components (..., 3, K, ·)."""
        lay = self.layout
        h = out[..., N_STATUS:].reshape(*out.shape[:-1], N_STATUS, lay.k, lay.per)
        return {"status": out[..., :N_STATUS], **{name: h[..., s] for name, s in lay.sl.items()}}

    def sample_outcome(self, states: np.ndarray, n_samples: int, rng: np.random.Generator) -> OutcomeSample:
        s = self._check_states(states)
        return type(self).sample_outcome_many([self], s, n_samples, rng)[0]

    @classmethod
    def sample_outcome_many(
        cls, models: Sequence[MLPOutcomeModel], states: np.ndarray, n_samples: int, rng: np.random.Generator
    ) -> list[OutcomeSample]:
        """One :class:`OutcomeSample` per model, all from the same start states (B, d)."""
        if not models:
            raise InvalidInputError("sample_outcome_many needs at least one model")
        m0 = models[0]
        key = m0.batch_key
        if any(m.batch_key != key for m in models):
            raise InvalidInputError("sample_outcome_many needs models with one batch_key")
        s = m0._check_states(states)
        out = cls._forward_many(models, s)  # (n_models, M, B, n_out)
        n_m, n_e, b, n_out = out.shape
        lay, k, per, sl = m0.layout, m0.layout.k, m0.layout.per, m0.layout.sl
        # (model, start, sample) → the flat offset of its member's output row; sample j uses member j mod M
        # (S ≥ M draws weigh every member equally). Only the drawn status's and component's outputs are read.
        row = _row_offsets(n_m, n_e, b, n_samples, n_out)  # (n_models, B, S)
        flat = out.reshape(-1)
        st = flat.take(row[..., None] + np.arange(N_STATUS))  # status logits (n_models, B, S, 3)
        status = np.argmax(st + rng.gumbel(size=st.shape), -1)  # (n_models, B, S)
        base = row + N_STATUS + status * (k * per)  # where the drawn status's K components start
        w = flat.take(base[..., None] + np.arange(0, k * per, per))  # component weight logits (…, K)
        comp = np.argmax(w + rng.gumbel(size=w.shape), -1)
        p = flat.take((base + comp * per)[..., None] + np.arange(per))  # the drawn component (…, per)
        arr = stacked("outcome", models, MLPOutcomeModel._arrays)
        if len(lay.cont):
            mu, ls = p[..., sl["mu"]], np.minimum(np.maximum(p[..., sl["ls"]], LOG_STD_MIN), LOG_STD_MAX)
            eps = rng.standard_normal(mu.shape)
            shift, scale = arr[-2][:, None, None, :], arr[-1][:, None, None, :]
            delta = (mu + np.exp(ls) * eps) * scale + shift
        if len(lay.cont) == s.shape[1]:
            end = s[None, :, None, :] + delta
        else:
            end = np.broadcast_to(s[None, :, None, :], (n_m, b, n_samples, s.shape[1])).copy()
            if len(lay.cont):
                end[..., lay.cont] += delta
        if len(lay.bin):
            logit = p[..., sl["bin"]]
            end[..., lay.bin] = (rng.random(logit.shape) < 1.0 / (1.0 + np.exp(-logit))).astype(np.float64)
        if lay.cat:
            logits, o = p[..., sl["cat"]], 0
            for i, n in lay.cat:
                g = logits[..., o : o + n] + rng.gumbel(size=(*logits.shape[:-1], n))
                end[..., i] = np.argmax(g, -1)
                o += n
        dmu = p[..., sl["dmu"].start]
        dls = np.minimum(np.maximum(p[..., sl["dls"].start], LOG_STD_MIN), LOG_STD_MAX)
        duration = np.maximum(np.expm1(dmu + np.exp(dls) * rng.standard_normal(dmu.shape)), 0.0)
        return [OutcomeSample(end[i], status[i], duration[i]) for i in range(n_m)]

    def sample(self, states: np.ndarray, n_steps: int, n_samples: int, rng: np.random.Generator) -> np.ndarray:
        """The :class:`Dynamics` view: (B, S, n, d) paths from each start to a sampled end (the last entry)."""
        return outcome_paths(self._check_states(states), self.sample_outcome(states, n_samples, rng).end, n_steps)

    @classmethod
    def sample_many(
        cls, models: Sequence[MLPOutcomeModel], states: np.ndarray, n_steps: int, n_samples: int,
        rng: np.random.Generator,
    ) -> np.ndarray:
        """(B, d) → (n_models, B, S, n, d), one batched evaluation for all models' members."""
        s = np.asarray(states, np.float64)
        outs = cls.sample_outcome_many(models, s, n_samples, rng)
        return outcome_paths(s, np.stack([o.end for o in outs]), n_steps)

    def status_probs(self, states: np.ndarray) -> np.ndarray:
        """(B, d) → (B, 3): P(success), P(failure), P(timeout), averaged over components and members."""
        s = self._check_states(states)
        if self._status_memo is not None:
            memo, i, arrays = self._status_memo
            if memo.key == (s.shape, s.tobytes()) and all(map(operator.is_, arrays, self._arrays())):
                # the last forward pass was on these states with these weights: its group's probabilities
                if memo.probs is None:
                    memo.probs = _softmax(memo.logits).mean(1)
                return memo.probs[i].copy()
        return _softmax(self._forward_many([self], s)[0, :, :, :N_STATUS]).mean(0)

    def epistemic(self, states: np.ndarray) -> np.ndarray:
        """(B, d) → (B,): spread of the members' expected continuous end state (mean std over dims, in
        units of the training deltas' std) plus the spread of their failure probability."""
        s = self._check_states(states)
        p = self._params(self._forward_many([self], s)[0])
        st = _softmax(p["status"])  # (M, B, 3)
        spread = st[..., 1].std(0)
        if len(self.layout.cont):
            w = _softmax(p["w"][..., 0]) * st[..., None]  # (M, B, 3, K)
            mean_end = (w[..., None] * p["mu"]).sum((-3, -2))  # (M, B, dc)
            spread = spread + mean_end.std(0).mean(-1)
        return spread

    # -- training ----------------------------------------------------------------------------------------
    def fit(self, activations: Activations, progress: bool = False) -> TrainReport:
        """Fit on one skill's recorded activations (start → end, status, duration)."""
        if len(activations) < 2:
            raise InvalidInputError(f"MLPOutcomeModel.fit needs at least 2 activations, got {len(activations)}")
        if activations.dim != self.spec.dim:
            raise InvalidInputError(
                f"activations have d = {activations.dim}, the model's StateSpec has dim = {self.spec.dim}"
            )
        c, lay = self.config, self.layout
        starts, ends = activations.starts, activations.ends
        self._check_discrete(starts, "start")
        self._check_discrete(ends, "end")
        x = lay.features(starts).astype(np.float32)
        self.in_mean, self.in_std = x.mean(0), np.maximum(x.std(0), 1e-3).astype(np.float32)
        delta = (ends - starts)[:, lay.cont]
        if len(lay.cont):  # a skill whose change is the same every time has std 0: floor it, centred on the mean
            self.delta_mean = delta.mean(0).astype(np.float32)
            self.delta_scale = np.maximum(delta.std(0), 1e-3).astype(np.float32)
        rng = np.random.default_rng(c.seed)
        n = len(activations)
        boot = torch.from_numpy(rng.poisson(1.0, (c.ensemble, n)).astype(np.float32))  # bootstrap weights
        if c.ensemble == 1:
            boot = torch.ones_like(boot)
        torch.manual_seed(c.seed)
        net = _StackedMLP(self)
        tx = torch.from_numpy((x - self.in_mean) / self.in_std)
        t_delta = torch.from_numpy(((delta - self.delta_mean) / self.delta_scale).astype(np.float32))
        t_bin = torch.from_numpy(ends[:, lay.bin].astype(np.float32))
        t_cat = [torch.from_numpy(np.rint(ends[:, i]).astype(np.int64)) for i, _ in lay.cat]
        t_status = torch.from_numpy(activations.status)
        t_dur = torch.from_numpy(np.log1p(activations.durations).astype(np.float32))

        def loss(idx: torch.Tensor) -> torch.Tensor:
            h = net(tx[idx])  # (M, b, n_out)
            p = self._params(h)
            sti = t_status[idx]
            lp_status = torch.log_softmax(p["status"], -1).gather(-1, sti[None, :, None].expand(h.shape[0], -1, 1))
            # the end / duration mixture of the status each activation really ended with: (M, b, K, ·)
            p = {k: v.gather(2, sti[None, :, None, None, None].expand(*v.shape[:2], 1, *v.shape[3:]))[:, :, 0]
                 for k, v in p.items() if k != "status"}
            comp = torch.zeros_like(p["w"][..., 0])
            if len(lay.cont):
                ls = p["ls"].clamp(LOG_STD_MIN, LOG_STD_MAX)
                z = (t_delta[idx][None, :, None, :] - p["mu"]) / ls.exp()
                comp = comp + (-0.5 * z**2 - ls - 0.5 * math.log(2 * math.pi)).sum(-1)
            dls = p["dls"][..., 0].clamp(LOG_STD_MIN, LOG_STD_MAX)
            zd = (t_dur[idx][None, :, None] - p["dmu"][..., 0]) / dls.exp()
            comp = comp - 0.5 * zd**2 - dls
            if len(lay.bin):
                comp = comp - nn.functional.binary_cross_entropy_with_logits(
                    p["bin"], t_bin[idx][None, :, None, :].expand_as(p["bin"]), reduction="none").sum(-1)
            o = 0
            for (_, k_), tc in zip(lay.cat, t_cat):
                lp = torch.log_softmax(p["cat"][..., o : o + k_], -1)
                comp = comp + lp.gather(-1, tc[idx][None, :, None, None].expand(*lp.shape[:-1], 1))[..., 0]
                o += k_
            nll = -lp_status[..., 0] - torch.logsumexp(torch.log_softmax(p["w"][..., 0], -1) + comp, -1)  # (M, b)
            wts = boot[:, idx]
            return (nll * wts).sum() / wts.sum().clamp_min(1.0)

        epochs = max(c.epochs, math.ceil(c.min_updates / math.ceil(n / c.batch_size)))
        self.report = train_minibatch([net], loss, n, epochs=epochs, batch_size=c.batch_size, lr=c.lr,
                                      weight_decay=c.weight_decay, seed=c.seed, desc="outcome model",
                                      progress=progress)
        net.export(self)
        return self.report

    def _check_discrete(self, states: np.ndarray, what: str) -> None:
        for i in self.spec.binary:
            if not np.isin(states[:, i], (0.0, 1.0)).all():
                raise InvalidInputError(f"binary dimension {i} of the activations' {what} states is not 0/1")
        for i, n in self.spec.categorical.items():
            v = states[:, i]
            if not (np.isclose(v, np.rint(v)).all() and (v >= 0).all() and (v <= n - 1).all()):
                raise InvalidInputError(f"categorical dimension {i} of the {what} states is not a code in 0..{n - 1}")

    # -- persistence: Checkpointable --------------------------------------------------------------------
    checkpoint_normalization = True

    def checkpoint_data(self) -> CheckpointData:
        """Settings and state spec, the members' stacked weights, the input and change statistics."""
        # torch.tensor copies: arrays stacked for inference are read-only, which torch.from_numpy warns about
        t = {f"w{i}": torch.tensor(w) for i, w in enumerate(self.weights)}
        t |= {f"b{i}": torch.tensor(b) for i, b in enumerate(self.biases)}
        norm = {k: getattr(self, k).tolist() for k in ("in_mean", "in_std", "delta_mean", "delta_scale")}
        return CheckpointData({"config": dataclasses.asdict(self.config), "spec": self.spec.to_json()}, t, norm)

    @classmethod
    def from_checkpoint(cls, checkpoint: Checkpoint) -> MLPOutcomeModel:
        """Every tensor and statistic is checked against the settings and the spec's dimensions."""
        spec = spec_from_json(checkpoint.config.get("spec"), str(checkpoint.config_file))
        m = cls(spec, checkpoint.settings(OutcomeConfig))
        m.weights = [checkpoint.tensor(f"w{i}", w.shape).numpy() for i, w in enumerate(m.weights)]
        m.biases = [checkpoint.tensor(f"b{i}", b.shape).numpy() for i, b in enumerate(m.biases)]
        n_in, n_c = m.layout.n_in, len(m.layout.cont)
        m.in_mean, m.in_std = checkpoint.stat("in_mean", n_in), checkpoint.stat("in_std", n_in, positive=True)
        m.delta_mean = checkpoint.stat("delta_mean", n_c)
        m.delta_scale = checkpoint.stat("delta_scale", n_c, positive=True)
        return m


def outcome_paths(starts: np.ndarray, ends: np.ndarray, n_steps: int) -> np.ndarray:
    """Paths of ``n_steps`` states from each start (B, d) to each sampled end (..., B, S, d) → (..., B, S, n, d).

    Only the last entry is a prediction; the straight line before it lets an outcome model stand wherever
    a step model's n-step path is expected (the composer scores the last state).
    """
    frac = (np.arange(1, n_steps + 1) / n_steps)[:, None]
    out = frac * (ends[..., None, :] - starts[:, None, None, :])
    out += starts[:, None, None, :]
    return out


class _StatusMemo:
    """The status logits (n_models, M, B, 3) of one forward pass of a group of models on the states ``key``
    (shape, bytes), and their member-averaged probabilities (n_models, B, 3) once asked for."""

    __slots__ = ("key", "logits", "probs")

    def __init__(self, key: tuple[Any, bytes], logits: np.ndarray) -> None:
        self.key, self.logits = key, logits
        self.probs: np.ndarray | None = None


@functools.lru_cache(maxsize=64)
def _row_offsets(n_models: int, n_members: int, b: int, n_samples: int, n_out: int) -> np.ndarray:
    """Flat offset of the output row read by (model, start, sample), shape (n_models, B, S): sample j reads
    member j mod M. Read-only (shared between calls)."""
    member = np.arange(n_samples) % n_members
    row = (np.arange(n_models)[:, None, None] * n_members + member[None, None, :]) * b + np.arange(b)[None, :, None]
    row = row * n_out
    row.flags.writeable = False
    return row


def _softmax(x: np.ndarray) -> np.ndarray:
    e = np.exp(x - x.max(-1, keepdims=True))
    return e / e.sum(-1, keepdims=True)


class _StackedMLP(nn.Module):
    """Torch view of an :class:`MLPOutcomeModel`'s M members as stacked weights (one bmm per layer)."""

    def __init__(self, m: MLPOutcomeModel) -> None:
        super().__init__()
        self.w = nn.ParameterList([nn.Parameter(torch.from_numpy(w.copy())) for w in m.weights])
        self.b = nn.ParameterList([nn.Parameter(torch.from_numpy(b.copy())) for b in m.biases])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = x[None].expand(self.w[0].shape[0], *x.shape)
        for i, (w, b) in enumerate(zip(self.w, self.b)):
            h = torch.baddbmm(b, h, w)
            if i < len(self.w) - 1:
                h = torch.tanh(h)
        return h

    def export(self, m: MLPOutcomeModel) -> None:
        m.weights = [w.detach().numpy().astype(np.float32).copy() for w in self.w]
        m.biases = [b.detach().numpy().astype(np.float32).copy() for b in self.b]
