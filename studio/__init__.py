"""TS Studio: controllers of constrained nonlinear systems in Takagi-Sugeno form.

Universe of discourse, input amplitude and rate limits, state limits and decay
rates in; a large, independently verified domain of attraction out (the thesis
*Set Point and Trajectory Tracking of Constrained Systems in Takagi-Sugeno
Form*, Ch. 2-7). In five lines::

    import tsstudio as ts

    project = ts.open_project("pendulum/exp-1")          # or a .tsproj.json file
    design = ts.synthesize(project, mc_runs=200)         # LMIs + independent checks
    print(design.det_Q, design.verification.summary())   # det Q ~ 3.11
    trace = ts.simulate(design, scenario=project)        # set-point change, GINA
    ts.export_bundle("exp-1-bundle", design, project, trace=trace)

The names below load on first use (PEP 562), so ``import tsstudio.model`` stays
free of the I/O layer and of viser.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from tsstudio.api import Project as Project
    from tsstudio.api import export_bundle as export_bundle
    from tsstudio.api import open_project as open_project
    from tsstudio.api import preset_names as preset_names
    from tsstudio.api import simulate as simulate
    from tsstudio.api import summarize as summarize
    from tsstudio.api import synthesize as synthesize
    from tsstudio.api import verify as verify
    from tsstudio.api import verify_bundle as verify_bundle
    from tsstudio.errors import CertificateError as CertificateError
    from tsstudio.errors import InfeasibleError as InfeasibleError
    from tsstudio.errors import SpecError as SpecError
    from tsstudio.errors import TSStudioError as TSStudioError
    from tsstudio.setpoint.scenario import Scenario as Scenario
    from tsstudio.sim.trace import Trace as Trace
    from tsstudio.synthesis.design import Design as Design
    from tsstudio.synthesis.design import DesignSpec as DesignSpec
    from tsstudio.synthesis.design import Verification as Verification
    from tsstudio.synthesis.nested import LevelSpec as LevelSpec
    from tsstudio.synthesis.nested import NestedDesign as NestedDesign
    from tsstudio.synthesis.nested import NestedSpec as NestedSpec
    from tsstudio.synthesis.nested import synthesize_nested as synthesize_nested

_LAZY = {
    "Project": "tsstudio.api",
    "export_bundle": "tsstudio.api",
    "open_project": "tsstudio.api",
    "preset_names": "tsstudio.api",
    "simulate": "tsstudio.api",
    "summarize": "tsstudio.api",
    "synthesize": "tsstudio.api",
    "verify": "tsstudio.api",
    "verify_bundle": "tsstudio.api",
    "CertificateError": "tsstudio.errors",
    "InfeasibleError": "tsstudio.errors",
    "SpecError": "tsstudio.errors",
    "TSStudioError": "tsstudio.errors",
    "Scenario": "tsstudio.setpoint.scenario",
    "Trace": "tsstudio.sim.trace",
    "Design": "tsstudio.synthesis.design",
    "DesignSpec": "tsstudio.synthesis.design",
    "Verification": "tsstudio.synthesis.design",
    "LevelSpec": "tsstudio.synthesis.nested",
    "NestedDesign": "tsstudio.synthesis.nested",
    "NestedSpec": "tsstudio.synthesis.nested",
    "synthesize_nested": "tsstudio.synthesis.nested",
}

__all__ = [
    "CertificateError",
    "Design",
    "DesignSpec",
    "InfeasibleError",
    "LevelSpec",
    "NestedDesign",
    "NestedSpec",
    "Project",
    "Scenario",
    "SpecError",
    "TSStudioError",
    "Trace",
    "Verification",
    "export_bundle",
    "open_project",
    "preset_names",
    "simulate",
    "summarize",
    "synthesize",
    "synthesize_nested",
    "verify",
    "verify_bundle",
]


def __getattr__(name: str) -> Any:
    """Load a public name on first use (PEP 562); submodules import as usual."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'tsstudio' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
