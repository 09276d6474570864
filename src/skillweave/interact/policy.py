r"""The learned policy π of §5.4: a Gaussian process with an RBF kernel (lengthscale 1) from state to step.

Hyperparameters are fixed (the thesis gives the kernel scale; nothing is optimised), so a fit is one
Cholesky factorisation and a prediction one kernel row times a cached vector. Three backends compute the
same posterior mean (tests check they agree):

- ``"sklearn"``: scikit-learn's ``GaussianProcessRegressor``. Measured against GPyTorch (bench_lfii.py),
  it is ~25× faster per single-state query and faster to fit on CPU, so of the two it is the one to use.
- ``"numpy"`` (default): the same SciPy Cholesky posterior as scikit-learn, plus *incremental* refits —
  Algorithm 1 only appends a demonstration to D \ D_I, so the factor is extended by a block update
  (O(n²m) for m new points) instead of refactorised (O(n³)); needed for the < 100 ms refit at 2k points
  on one shared core. Queries also skip scikit-learn's input validation.
- ``"gpytorch"``: kept as a reference and for large batched queries in the later latent-space part.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skillweave.core.optional import require
from skillweave.core.validation import InvalidInputError, check_finite


@dataclass(frozen=True)
class GPPolicyConfig:
    """Fixed GP hyperparameters.

    Args:
        lengthscale: RBF lengthscale (thesis: 1).
        signal_var: prior variance of each action component (≈ squared step size).
        noise_var: observation noise variance (demonstrator's directional noise × step).
        max_points: training points kept (evenly strided subsample above it).
        context_dims: trailing input columns that are a discrete context (kernel δ on them; see GPPolicy).
        max_action_norm: predicted steps are shortened to this norm (None: no limit).
        backend: ``"numpy"``, ``"sklearn"`` or ``"gpytorch"``.
    """

    lengthscale: float = 1.0
    signal_var: float = 0.01
    noise_var: float = 1e-4
    max_points: int = 2000
    context_dims: int = 0
    max_action_norm: float | None = 0.1
    backend: str = "numpy"

    def __post_init__(self) -> None:
        if self.backend not in ("numpy", "sklearn", "gpytorch"):
            raise InvalidInputError(f"GP backend must be 'numpy', 'sklearn' or 'gpytorch', got {self.backend!r}")
        if self.context_dims < 0:
            raise InvalidInputError(f"context_dims must be >= 0, got {self.context_dims}")
        if self.lengthscale <= 0 or self.signal_var <= 0 or self.noise_var <= 0:
            raise InvalidInputError("lengthscale, signal_var and noise_var must be positive")


class GPPolicy:
    """GP regression from policy inputs (n, d_in) to actions (n, d_a); zero action before the first fit.

    With ``context_dims = c`` the last c input columns are a discrete context (e.g. the task phase) and
    the kernel is RBF(continuous part) × δ(context): points in different contexts are uncorrelated, so the
    posterior factorises into one GP per context — same mean as one GP on the joint data, far cheaper.
    """

    def __init__(self, config: GPPolicyConfig | None = None):
        self.config = config or GPPolicyConfig()
        self._models: dict[tuple[float, ...], object] = {}
        self._d_in: int | None = None
        self._d_a: int | None = None
        self.n_train = 0

    @property
    def fitted(self) -> bool:
        return bool(self._models)

    @property
    def action_dim(self) -> int | None:
        """d_a of the actions it was fitted on (None before the first fit)."""
        return self._d_a

    @property
    def _model(self) -> object | None:
        """The single model when there is one context (tests and benchmarks inspect it)."""
        return next(iter(self._models.values())) if len(self._models) == 1 else None

    def _split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = self.config.context_dims
        return (x[:, : x.shape[1] - c], x[:, x.shape[1] - c :]) if c else (x, np.zeros((x.shape[0], 0)))

    def fit(self, inputs: np.ndarray, actions: np.ndarray) -> GPPolicy:
        """Fit on inputs (n, d_in) and actions (n, d_a); n = 0 resets to the unfitted policy.

        Refitting on a training set that extends the previous one (per context) is incremental.
        """
        x = check_finite(inputs, "policy inputs")
        y = check_finite(actions, "policy actions")
        if x.ndim != 2 or y.ndim != 2 or x.shape[0] != y.shape[0]:
            raise InvalidInputError(f"inputs (n, d_in) and actions (n, d_a) must match, got {x.shape}, {y.shape}")
        if x.shape[1] <= self.config.context_dims:
            raise InvalidInputError(f"inputs need more than context_dims={self.config.context_dims} columns")
        self._d_in, self._d_a = x.shape[1], y.shape[1]
        if x.shape[0] == 0:
            self._models, self.n_train = {}, 0
            return self
        if x.shape[0] > self.config.max_points:
            keep = np.linspace(0, x.shape[0] - 1, self.config.max_points).round().astype(int)
            x, y = x[keep], y[keep]
        self.n_train = x.shape[0]
        cont, ctx = self._split(x)
        keys, inv = np.unique(ctx, axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        models: dict[tuple[float, ...], object] = {}
        for g, key in enumerate(map(tuple, keys)):
            rows = inv == g
            xg, yg = cont[rows], y[rows]
            if self.config.backend == "numpy":
                old = self._models.get(key)
                models[key] = (old if isinstance(old, _NumpyGP) else _NumpyGP(self.config)).fit(xg, yg)
            elif self.config.backend == "sklearn":
                models[key] = _fit_sklearn(xg, yg, self.config)
            else:
                models[key] = _TorchGP(xg, yg, self.config)
        self._models = models
        return self

    def predict(self, inputs: np.ndarray) -> np.ndarray:
        """Posterior-mean actions for inputs (m, d_in) -> (m, d_a), norm-limited; unseen context: zero."""
        x = np.atleast_2d(np.asarray(inputs, dtype=np.float64))
        if self._d_in is not None and x.shape[1] != self._d_in:
            raise InvalidInputError(f"policy expects inputs with {self._d_in} features, got {x.shape[1]}")
        mean = np.zeros((x.shape[0], self._d_a or 2))
        if not self._models:
            return mean
        cont, ctx = self._split(x)
        if len(self._models) == 1 and ctx.shape[1] == 0:
            mean = _predict(next(iter(self._models.values())), cont)
        else:
            keys, inv = np.unique(ctx, axis=0, return_inverse=True)
            inv = inv.reshape(-1)
            for g, key in enumerate(map(tuple, keys)):
                model = self._models.get(key)
                if model is not None:
                    rows = inv == g
                    mean[rows] = _predict(model, cont[rows])
        cap = self.config.max_action_norm
        if cap is not None:
            norm = np.linalg.norm(mean, axis=1, keepdims=True)
            mean = mean * np.minimum(1.0, cap / np.maximum(norm, 1e-12))
        return mean

    def act(self, policy_input: np.ndarray) -> np.ndarray:
        """One action (d_a,) for one input (d_in,)."""
        return self.predict(policy_input[None])[0]


class _NumpyGP:
    """Exact GP posterior mean with a Cholesky factor that grows when the training set is extended."""

    def __init__(self, cfg: GPPolicyConfig):
        self.cfg = cfg
        self.x = np.zeros((0, 0))
        self.chol = np.zeros((0, 0))
        self.alpha = np.zeros((0, 0))
        self.appended = False  # whether the last fit was a block update (for benchmarks/tests)

    def _k(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        d2 = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * a @ b.T
        return self.cfg.signal_var * np.exp(-0.5 / self.cfg.lengthscale**2 * np.maximum(d2, 0.0))

    def fit(self, x: np.ndarray, y: np.ndarray) -> _NumpyGP:
        from scipy.linalg import cho_solve, cholesky, solve_triangular

        n_old = self.x.shape[0]
        extends = 0 < n_old < x.shape[0] and self.x.shape[1] == x.shape[1] and np.array_equal(x[:n_old], self.x)
        if extends:
            new = x[n_old:]
            b = self._k(self.x, new)
            c = self._k(new, new) + self.cfg.noise_var * np.eye(new.shape[0])
            l21 = solve_triangular(self.chol, b, lower=True, check_finite=False).T
            l22 = cholesky(c - l21 @ l21.T, lower=True, check_finite=False)
            chol = np.zeros((x.shape[0], x.shape[0]))
            chol[:n_old, :n_old] = self.chol
            chol[n_old:, :n_old] = l21
            chol[n_old:, n_old:] = l22
        else:
            k = self._k(x, x)
            k[np.diag_indices_from(k)] += self.cfg.noise_var
            chol = cholesky(k, lower=True, check_finite=False)
        self.appended = extends
        self.x, self.chol = x.copy(), chol
        self.alpha = cho_solve((chol, True), y, check_finite=False)
        return self

    def predict(self, x: np.ndarray) -> np.ndarray:
        return self._k(x, self.x) @ self.alpha


def _predict(model: object, x: np.ndarray) -> np.ndarray:
    if isinstance(model, _TorchGP):
        return _predict_gpytorch(model, x)
    return np.asarray(model.predict(x)).reshape(x.shape[0], -1)  # type: ignore[attr-defined]


def _fit_sklearn(x: np.ndarray, y: np.ndarray, cfg: GPPolicyConfig) -> object:
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel

    kernel = ConstantKernel(cfg.signal_var, "fixed") * RBF(cfg.lengthscale, "fixed")
    gp = GaussianProcessRegressor(kernel=kernel, alpha=cfg.noise_var, optimizer=None, normalize_y=False)
    return gp.fit(x, y)


class _TorchGP:
    """Exact GPyTorch model with fixed hyperparameters, one independent output per action component."""

    def __init__(self, x: np.ndarray, y: np.ndarray, cfg: GPPolicyConfig):
        import torch

        gpytorch = require("gpytorch", "gpytorch", "The GP policy's 'gpytorch' backend")

        tx = torch.as_tensor(x, dtype=torch.float64)
        ty = torch.as_tensor(y.T.copy(), dtype=torch.float64)  # (d_a, n): batched independent outputs
        batch = torch.Size([y.shape[1]])
        lik = gpytorch.likelihoods.GaussianLikelihood(batch_shape=batch).double()
        lik.noise = cfg.noise_var

        class Exact(gpytorch.models.ExactGP):
            def __init__(self) -> None:
                super().__init__(tx, ty, lik)
                self.mean_module = gpytorch.means.ZeroMean(batch_shape=batch)
                self.covar_module = gpytorch.kernels.ScaleKernel(
                    gpytorch.kernels.RBFKernel(batch_shape=batch), batch_shape=batch
                )

            def forward(self, z):  # type: ignore[no-untyped-def]
                return gpytorch.distributions.MultivariateNormal(self.mean_module(z), self.covar_module(z))

        model = Exact().double()
        model.covar_module.base_kernel.lengthscale = cfg.lengthscale
        model.covar_module.outputscale = cfg.signal_var
        model.eval()
        lik.eval()
        self.model, self.torch, self.gpytorch = model, torch, gpytorch
        # Build the prediction cache now so that fit, not the first query, pays for the solve.
        _predict_gpytorch(self, x[:1])


def _predict_gpytorch(m: _TorchGP, x: np.ndarray) -> np.ndarray:
    torch, gpytorch = m.torch, m.gpytorch
    with torch.no_grad(), gpytorch.settings.fast_pred_var(), gpytorch.settings.max_cholesky_size(10**6):
        tx = torch.as_tensor(x, dtype=torch.float64)
        mean = m.model(tx).mean  # (d_a, m)
    return mean.T.numpy()
