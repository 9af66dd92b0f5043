"""Set points (Ch. 6): the GINA reference governor and the allowed equilibria.

``governor_for(design, x_d, strategy)`` gives a :class:`Governor` of one of
``STRATEGIES``: Alg. 6.3.1 (:class:`OptimalGovernor`), Thm 6.4.2
and Cor. 6.4.2 (:class:`SingleLevelGovernor`), Alg. 6.4.1 (:class:`FuzzyGovernor`) and
Alg. 6.5.1 (:class:`CurveGovernor`), all on the shared loop
:class:`SegmentGovernor` and the closed forms of Sec. 6.3-6.4. The switching
laws of Ch. 4-5 (``tsstudio.setpoint.switching``) are re-exported too. Set-point
scenarios are in ``tsstudio.setpoint.scenario`` (not imported here: they pull
in the simulator and the synthesis).
"""

from tsstudio.setpoint.curve import CurveGovernor as CurveGovernor
from tsstudio.setpoint.equilibria import Equilibria as Equilibria
from tsstudio.setpoint.equilibria import equilibria_of as equilibria_of
from tsstudio.setpoint.fuzzy import FuzzyGovernor as FuzzyGovernor
from tsstudio.setpoint.gina import STRATEGIES as STRATEGIES
from tsstudio.setpoint.gina import governor_for as governor_for
from tsstudio.setpoint.governor import Governor as Governor
from tsstudio.setpoint.governor import GovernorStep as GovernorStep
from tsstudio.setpoint.governor import SegmentGovernor as SegmentGovernor
from tsstudio.setpoint.governor import binding_input as binding_input
from tsstudio.setpoint.governor import input_level as input_level
from tsstudio.setpoint.governor import largest_feasible_c as largest_feasible_c
from tsstudio.setpoint.governor import reference_equilibrium as reference_equilibrium
from tsstudio.setpoint.governor import state_level as state_level
from tsstudio.setpoint.optimal import OptimalGovernor as OptimalGovernor
from tsstudio.setpoint.single_level import SingleLevelGovernor as SingleLevelGovernor
from tsstudio.setpoint.switching import (
    MultipleLyapunovSwitching as MultipleLyapunovSwitching,
)
from tsstudio.setpoint.switching import NestedSwitching as NestedSwitching
from tsstudio.setpoint.switching import RFSSwitching as RFSSwitching
from tsstudio.setpoint.switching import Smoothing as Smoothing
from tsstudio.setpoint.switching import SwitchingLaw as SwitchingLaw
from tsstudio.setpoint.switching import check_switches as check_switches
from tsstudio.setpoint.switching import common_lyapunov as common_lyapunov
from tsstudio.setpoint.switching import innermost as innermost

__all__ = [
    "STRATEGIES",
    "CurveGovernor",
    "Equilibria",
    "FuzzyGovernor",
    "Governor",
    "GovernorStep",
    "MultipleLyapunovSwitching",
    "NestedSwitching",
    "OptimalGovernor",
    "RFSSwitching",
    "SegmentGovernor",
    "SingleLevelGovernor",
    "Smoothing",
    "SwitchingLaw",
    "binding_input",
    "check_switches",
    "common_lyapunov",
    "equilibria_of",
    "governor_for",
    "innermost",
    "input_level",
    "largest_feasible_c",
    "reference_equilibrium",
    "state_level",
]
