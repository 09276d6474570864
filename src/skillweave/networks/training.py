"""One minibatch training loop (Adam + weight decay, optional early stopping) shared by the learned models."""

from __future__ import annotations

import copy
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import torch
from torch import nn
from tqdm.auto import tqdm


@dataclass
class TrainReport:
    """What a fit did: epochs run, whether early stopping fired, loss curves and wall time."""

    epochs_run: int
    best_epoch: int
    stopped_early: bool
    train_loss: list[float] = field(default_factory=list)
    val_loss: list[float] = field(default_factory=list)
    seconds: float = 0.0


def train_minibatch(
    modules: Sequence[nn.Module],
    loss_fn: Callable[[torch.Tensor], torch.Tensor],
    n_train: int,
    *,
    epochs: int,
    batch_size: int,
    lr: float,
    weight_decay: float,
    seed: int,
    val_fn: Callable[[], float] | None = None,
    patience: int | None = None,
    lr_decay_steps: int | None = None,
    desc: str = "train",
    progress: bool = False,
) -> TrainReport:
    """Minimise ``loss_fn(batch_indices)`` (mean loss of the rows with those indices) with Adam.

    With ``val_fn`` and ``patience``, training stops after ``patience`` epochs without a lower validation
    loss and the best weights are restored.

    Args:
        modules: the modules whose parameters are trained (put in train mode while training).
        loss_fn: indices, shape (b,) int64 → scalar loss.
        n_train: number of training rows.
        epochs / batch_size / lr / weight_decay: optimiser settings (thesis: Adam, wd 1e-6, batch 120).
        seed: shuffling seed.
        val_fn: evaluates the validation loss (called in eval mode).
        patience: early-stopping patience in epochs; ``None`` disables it.
        lr_decay_steps: decay the learning rate linearly to zero over this many optimiser steps
            (``None``: constant).
    """
    params = [p for m in modules for p in m.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=lr, weight_decay=weight_decay)
    sched = None
    if lr_decay_steps is not None:
        n_decay = max(int(lr_decay_steps), 1)
        sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda k: max(0.0, 1.0 - k / n_decay))
    gen = torch.Generator().manual_seed(seed)
    report = TrainReport(epochs_run=0, best_epoch=0, stopped_early=False)
    best, best_state, bad = np.inf, None, 0
    t0 = time.perf_counter()
    bar = tqdm(range(epochs), desc=desc, disable=not progress, leave=False)
    for epoch in bar:
        for m in modules:
            m.train()
        perm = torch.randperm(n_train, generator=gen)
        total, count = 0.0, 0
        for i in range(0, n_train, batch_size):
            idx = perm[i : i + batch_size]
            if len(idx) < 2 and n_train >= 2:
                continue  # batch norm cannot train on a single row
            loss = loss_fn(idx)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            if sched is not None:
                sched.step()
            total += float(loss.detach()) * len(idx)
            count += len(idx)
        report.train_loss.append(total / max(count, 1))
        report.epochs_run = epoch + 1
        if val_fn is not None:
            for m in modules:
                m.eval()
            with torch.no_grad():
                v = float(val_fn())
            report.val_loss.append(v)
            if v < best - 1e-6:
                best, bad, report.best_epoch = v, 0, epoch + 1
                if patience is not None:
                    best_state = [copy.deepcopy(m.state_dict()) for m in modules]
            else:
                bad += 1
                if patience is not None and bad >= patience:
                    report.stopped_early = True
                    break
        else:
            report.best_epoch = epoch + 1
        bar.set_postfix(loss=f"{report.train_loss[-1]:.4f}")
    if best_state is not None:
        for m, s in zip(modules, best_state):
            m.load_state_dict(s)
    for m in modules:
        m.eval()
    report.seconds = time.perf_counter() - t0
    return report


class TrainSettings(Protocol):
    """The optimiser settings a model's config carries (GSE, BC policy, dynamics, VAE configs)."""

    epochs: int
    batch_size: int
    lr: float
    weight_decay: float
    patience: int | None
    seed: int


def train_with(
    settings: TrainSettings,
    modules: Sequence[nn.Module],
    loss_fn: Callable[[torch.Tensor], torch.Tensor],
    n_train: int,
    val_fn: Callable[[], float] | None = None,
    desc: str = "train",
    progress: bool = False,
) -> TrainReport:
    """:func:`train_minibatch` with a config's optimiser settings; early stopping (``settings.patience``)
    only where there is a validation loss."""
    return train_minibatch(
        modules,
        loss_fn,
        n_train,
        epochs=settings.epochs,
        batch_size=settings.batch_size,
        lr=settings.lr,
        weight_decay=settings.weight_decay,
        seed=settings.seed,
        val_fn=val_fn,
        patience=settings.patience if val_fn is not None else None,
        desc=desc,
        progress=progress,
    )
