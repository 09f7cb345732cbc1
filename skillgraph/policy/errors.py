"""Errors the policy package raises on purpose, rooted in ``skillgraph.errors``."""

from __future__ import annotations

from skillgraph.errors import SkillGraphError


class PolicyInputError(SkillGraphError, ValueError):
    """A frame, a dataset or a joint vector does not have the shape or type the policy needs."""

    exit_code = 13

    def __init__(self, what: str, expected: str, got: str):
        self.what, self.expected, self.got = what, expected, got
        super().__init__(f"{what}: expected {expected}, got {got}")


class OutOfDistributionError(SkillGraphError):
    """The predicted joint configuration lies outside what the demonstrations cover.

    Raised by the GMM's ``gate`` refinement instead of moving the arm to an unlikely pose.

    Attributes:
        a_in: The refused prediction, shape (D,), radians.
        log_likelihood: Its mixture log-density (nats).
        threshold: The calibrated log-density below which a prediction is refused (nats).
        component: Index of the nearest mixture component (Mahalanobis).
        mahalanobis: Distance to that component (dimensionless).

    """

    exit_code = 14

    def __init__(self, a_in, log_likelihood: float, threshold: float, component: int,
                 mahalanobis: float, calibration: str):
        self.a_in, self.log_likelihood, self.threshold = a_in, log_likelihood, threshold
        self.component, self.mahalanobis = component, mahalanobis
        super().__init__(
            f"predicted joint configuration is outside the demonstrations: log-likelihood "
            f"{log_likelihood:.2f} < threshold {threshold:.2f} ({calibration}); nearest component "
            f"{component} at Mahalanobis distance {mahalanobis:.2f}"
        )


class DatasetError(SkillGraphError):
    """A demonstration dataset is missing, malformed, or does not fit the request.

    Also raised when an evaluation would run on scenes (seeds) the checkpoint was trained on.
    """

    exit_code = 15
