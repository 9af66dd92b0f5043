"""Trajectories through waypoints (thesis Ch. 8): flat outputs and Algorithm 8.2.1.

``flatness``: the flat output of a linear SISO system (Ex. 2.5.1), the
parametrisation of states and input from it, and polynomial pieces in
normalised time (2.56). ``waypoints``: Algorithm 8.2.1 with the bisection (8.8)
on decoupled SISO flat subsystems that share coupled constraints, and the
Ballbot's subsystems (12.7)-(12.9).
"""

from __future__ import annotations

from tsstudio.tracking.error import (
    VTOL_F_12_21,
    ErrorDesign,
    ErrorModel,
    SenlBounds,
    between_margin,
    design_error,
    ex_9_2_1_spec,
    lo_error_model,
    pendulum_error_model,
    project_gain,
    senl_bounds,
    senl_error_model,
    vtol_command,
    vtol_error_model,
    vtol_jacobians,
)
from tsstudio.tracking.flatness import (
    FlatSystem,
    TSFlatness,
    flat_system,
    hermite_coefficients,
    poly_derivatives,
    ts_flatness,
)
from tsstudio.tracking.lisa import (
    LisaResult,
    NumericalLevel,
    alpha_controller,
    alpha_error_input,
    alpha_lisa,
    error_limits,
    eta_closed_form,
    eta_numerical,
    example_10_2_1,
    linear_level,
    static_allocation,
)
from tsstudio.tracking.waypoints import (
    Constraint,
    FlatPlant,
    Piece,
    TrajectoryResult,
    algorithm_821,
    ballbot_plant,
    bisect_time,
    replan,
    sample,
    state_at,
)

__all__ = [
    "VTOL_F_12_21",
    "ErrorDesign",
    "ErrorModel",
    "SenlBounds",
    "between_margin",
    "design_error",
    "ex_9_2_1_spec",
    "lo_error_model",
    "pendulum_error_model",
    "project_gain",
    "senl_bounds",
    "senl_error_model",
    "vtol_command",
    "vtol_error_model",
    "vtol_jacobians",
    "LisaResult",
    "NumericalLevel",
    "alpha_controller",
    "alpha_error_input",
    "alpha_lisa",
    "error_limits",
    "eta_closed_form",
    "eta_numerical",
    "example_10_2_1",
    "linear_level",
    "static_allocation",
    "Constraint",
    "FlatPlant",
    "FlatSystem",
    "Piece",
    "TSFlatness",
    "TrajectoryResult",
    "algorithm_821",
    "ballbot_plant",
    "bisect_time",
    "flat_system",
    "hermite_coefficients",
    "poly_derivatives",
    "replan",
    "sample",
    "state_at",
    "ts_flatness",
]
