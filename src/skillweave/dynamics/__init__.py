"""Latent state (VAE) and per-skill forward dynamics: learned MLP/MDN models and analytic ones."""

from skillweave.dynamics.activations import Activations
from skillweave.dynamics.analytic import AnalyticDynamics
from skillweave.dynamics.collect import ExplorationSchedule, collect_activations, run_sequence
from skillweave.dynamics.initiation import InitiationData, InitiationModel
from skillweave.dynamics.metrics import nstep_errors
from skillweave.dynamics.mlp import DynamicsTrainConfig, MLPDynamics
from skillweave.dynamics.outcome import MLPOutcomeModel, OutcomeConfig
from skillweave.dynamics.retrieval import RetrievalModel
from skillweave.dynamics.vae import VAE, VAEConfig, VAEStateEncoder

__all__ = [
    "VAE",
    "Activations",
    "AnalyticDynamics",
    "DynamicsTrainConfig",
    "ExplorationSchedule",
    "InitiationData",
    "InitiationModel",
    "MLPDynamics",
    "MLPOutcomeModel",
    "OutcomeConfig",
    "RetrievalModel",
    "VAEConfig",
    "VAEStateEncoder",
    "collect_activations",
    "nstep_errors",
    "run_sequence",
]
