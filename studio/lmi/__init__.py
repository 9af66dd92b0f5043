"""LMI problems: a small builder with a cvxpy path and a direct Clarabel path."""

from studio.lmi.backends import ClarabelBackend as ClarabelBackend
from studio.lmi.backends import CvxpyBackend as CvxpyBackend
from studio.lmi.backends import get_backend as get_backend
from studio.lmi.problem import LMIBlock as LMIBlock
from studio.lmi.problem import LMIProblem as LMIProblem
from studio.lmi.problem import LMISolution as LMISolution
from studio.lmi.problem import MatrixVar as MatrixVar
from studio.lmi.problem import Term as Term

__all__ = [
    "ClarabelBackend",
    "CvxpyBackend",
    "LMIBlock",
    "LMIProblem",
    "LMISolution",
    "MatrixVar",
    "Term",
    "get_backend",
]
