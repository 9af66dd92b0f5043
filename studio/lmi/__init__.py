"""LMI problems: a small builder with a cvxpy path, a direct Clarabel path and the
arrow interior-point method for large DA problems."""

from tsstudio.lmi.arrow import ArrowBackend as ArrowBackend
from tsstudio.lmi.backends import AutoBackend as AutoBackend
from tsstudio.lmi.backends import ClarabelBackend as ClarabelBackend
from tsstudio.lmi.backends import CvxpyBackend as CvxpyBackend
from tsstudio.lmi.backends import arrow_backend as arrow_backend
from tsstudio.lmi.backends import get_backend as get_backend
from tsstudio.lmi.bridge import BridgeResult as BridgeResult
from tsstudio.lmi.bridge import check_bridge as check_bridge
from tsstudio.lmi.bridge import design_bridge as design_bridge
from tsstudio.lmi.bridge import needs_bridge as needs_bridge
from tsstudio.lmi.problem import LMIBlock as LMIBlock
from tsstudio.lmi.problem import LMIProblem as LMIProblem
from tsstudio.lmi.problem import LMISolution as LMISolution
from tsstudio.lmi.problem import MatrixVar as MatrixVar
from tsstudio.lmi.problem import Term as Term
from tsstudio.lmi.workingset import WorkingSetBackend as WorkingSetBackend

__all__ = [
    "ArrowBackend",
    "AutoBackend",
    "BridgeResult",
    "ClarabelBackend",
    "CvxpyBackend",
    "LMIBlock",
    "LMIProblem",
    "LMISolution",
    "MatrixVar",
    "Term",
    "WorkingSetBackend",
    "arrow_backend",
    "check_bridge",
    "design_bridge",
    "get_backend",
    "needs_bridge",
]
