"""One error hierarchy for TS Studio: every message names the field, value and range."""

from __future__ import annotations

__all__ = ["CertificateError", "InfeasibleError", "SpecError", "TSStudioError"]


class TSStudioError(Exception):
    """Base class of every error TS Studio raises on purpose."""


class SpecError(TSStudioError, ValueError):
    """Bad user input: the message names the field, the value and the allowed range."""


class InfeasibleError(TSStudioError):
    """An LMI problem is infeasible or numerically hard; names the family."""


class CertificateError(TSStudioError):
    """The solver reported success but the independent check disagrees."""
