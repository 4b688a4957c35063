"""State estimation: joint velocity from encoders, F/T conditioning, momentum observer."""

from typing import TYPE_CHECKING

from roboctl._lazy import lazy_exports

if TYPE_CHECKING:
    from roboctl.estimators.butterworth import ButterworthFilter
    from roboctl.estimators.estimator import Estimator
    from roboctl.estimators.finite_difference import (
        FilteredDifferenceEstimator,
        FiniteDifferenceEstimator,
    )
    from roboctl.estimators.ft_conditioning import ForceTorqueConditioner
    from roboctl.estimators.kalman import KalmanModel, KalmanVelocityEstimator
    from roboctl.estimators.momentum_observer import MomentumObserver
    from roboctl.estimators.pipeline import EstimatorPipeline

__all__ = [
    "ButterworthFilter",
    "Estimator",
    "EstimatorPipeline",
    "FilteredDifferenceEstimator",
    "FiniteDifferenceEstimator",
    "ForceTorqueConditioner",
    "KalmanModel",
    "KalmanVelocityEstimator",
    "MomentumObserver",
]

lazy_exports(__name__, __file__)
