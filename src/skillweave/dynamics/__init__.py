"""Latent state (VAE) and per-skill forward dynamics: learned MLP/MDN models and analytic ones."""

from skillweave.dynamics.analytic import AnalyticDynamics
from skillweave.dynamics.metrics import nstep_errors
from skillweave.dynamics.mlp import DynamicsTrainConfig, MLPDynamics
from skillweave.dynamics.vae import VAE, VAEConfig, VAEStateEncoder

__all__ = [
    "VAE",
    "AnalyticDynamics",
    "DynamicsTrainConfig",
    "MLPDynamics",
    "VAEConfig",
    "VAEStateEncoder",
    "nstep_errors",
]
