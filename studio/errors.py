"""One error hierarchy for TS Studio: every message names the field, value and range."""

from __future__ import annotations

__all__ = [
    "CertificateError",
    "InfeasibleError",
    "NumericallyHardError",
    "SpecError",
    "TSStudioError",
]


class TSStudioError(Exception):
    """Base class of every error TS Studio raises on purpose."""


class SpecError(TSStudioError, ValueError):
    """Bad user input: the message names the field, the value and the allowed range."""


class InfeasibleError(TSStudioError):
    """An LMI problem is infeasible; names the family and the proof.

    Raised only with a proof: a Farkas ray that numpy confirmed
    (tsstudio.lmi.certificate) or an analytic argument (a fixed gain that
    cannot reach the decay rate). ``label`` is the word the CLI prints.
    """

    label = "infeasible"

    def __init__(
        self,
        message: str,
        certificate: object = None,
        conic: object = None,
        ray: object = None,
        tried: tuple[str, ...] = (),
    ) -> None:
        super().__init__(message)
        self.certificate = certificate
        """The numpy check of the ray (tsstudio.lmi.certificate.RayCheck) or None."""
        self.conic = conic
        """The conic data the ray was checked on (A, b, cones) or None."""
        self.ray = ray
        """The confirmed ray or None."""
        self.tried = tried
        """What the solve cascade tried, one line per solve."""


class NumericallyHardError(InfeasibleError):
    """Every solver path stalled and none proved infeasibility.

    The message says "numerically hard, not shown infeasible" and lists what
    was tried (each path with its native status and time). A subclass of
    InfeasibleError so callers that skip infeasible candidates (the UoD
    search) and the CLI's exit code 3 treat it alike.
    """

    label = "numerically hard"


class CertificateError(TSStudioError):
    """The solver reported success but the independent check disagrees."""
