"""Prognosis: remaining useful life of a faulty actuator, and how good the predictions were."""

from .gp import GPBatch
from .metrics import (
    PredictionSet,
    alpha_lambda,
    convergence,
    cumulative_relative_accuracy,
    prognostic_horizon,
    relative_accuracy,
)
from .prognoser import GPPrognoser, Prediction, PrognosisConfig

__all__ = [
    "GPBatch",
    "GPPrognoser",
    "Prediction",
    "PredictionSet",
    "PrognosisConfig",
    "alpha_lambda",
    "convergence",
    "cumulative_relative_accuracy",
    "prognostic_horizon",
    "relative_accuracy",
]
