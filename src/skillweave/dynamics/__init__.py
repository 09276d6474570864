"""Per-skill forward dynamics: learned MLP/MDN models and analytic ones (the VAE latent state they run on
is in ``skillweave.representation``)."""

from skillweave.dynamics.activations import Activations
from skillweave.dynamics.analytic import AnalyticDynamics
from skillweave.dynamics.collect import ExplorationSchedule, collect_activations, run_sequence
from skillweave.dynamics.initiation import InitiationData, InitiationModel
from skillweave.dynamics.metrics import nstep_errors
from skillweave.dynamics.mlp import DynamicsTrainConfig, MLPDynamics
from skillweave.dynamics.outcome import MLPOutcomeModel, OutcomeConfig
from skillweave.dynamics.retrieval import RetrievalModel

__all__ = [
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
    "collect_activations",
    "nstep_errors",
    "run_sequence",
]
