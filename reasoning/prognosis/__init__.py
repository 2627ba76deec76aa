"""Prognosis: remaining useful life of a faulty actuator, and how good the predictions were."""

from .metrics import (
    PredictionSet,
    alpha_lambda,
    convergence,
    cumulative_relative_accuracy,
    prognostic_horizon,
    relative_accuracy,
)

__all__ = [
    "PredictionSet",
    "alpha_lambda",
    "convergence",
    "cumulative_relative_accuracy",
    "prognostic_horizon",
    "relative_accuracy",
]
