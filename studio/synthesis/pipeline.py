"""The set-point synthesis pipeline (Ch. 2-3): DesignSpec -> Design.

``synthesize(spec)`` builds the T-S model on the UoD, the gains (fixed, LQR per
vertex (7.4), or co-designed, Rmk 3.2.2), solves the DA LMIs (Thm 3.2.2/3.2.3,
Prop. 3.2.1, Lemma 2.2.2) with UoD and state boxes (3.5a), optionally runs
Algorithm 3.2.1 (UoD optimisation, level enlargement), and verifies the result
independently (verify.py). The Design records everything.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from tsstudio.lmi.backends import get_backend
from tsstudio.synthesis import level as level_mod
from tsstudio.synthesis import verify as verify_mod
from tsstudio.synthesis.design import Design, DesignSpec, LevelInfo, Progress, Proof
from tsstudio.synthesis.solve import Backend, build_loop, solve_da

__all__ = ["REPAIRS", "solved", "synthesize", "verified"]

REPAIRS = 3
"""Times an enlarged level is lowered below a counterexample and verified again."""


def synthesize(
    spec: DesignSpec,
    backend: Backend | None = None,
    progress: Progress | None = None,
    verify: bool = True,
    on_solved: Callable[[Design], None] | None = None,
    on_proof: Callable[[Design, Proof], None] | None = None,
) -> Design:
    """Full pipeline: (UoD search) -> DA LMIs -> (level enlargement) -> verification.

    ``on_solved`` receives the design before its verification (to show it early),
    ``on_proof`` the design and the proof half of its verification
    (``verify.prove``) before the sampled checks run. The two halves are
    ``solved`` and ``verified``.
    """
    design = solved(spec, backend, progress)
    if on_solved is not None:
        on_solved(design)
    if verify:
        design = verified(design, progress, on_proof)
    if progress is not None:
        progress("done", 1.0)
    return design


def solved(
    spec: DesignSpec,
    backend: Backend | None = None,
    progress: Progress | None = None,
) -> Design:
    """(UoD search) -> DA LMIs -> (level enlargement): the unverified Design
    (its ``synthesis`` and ``loop`` set, its ``verification`` None)."""

    def say(phase: str, frac: float) -> None:
        if progress is not None:
            progress(phase, frac)

    backend = backend or get_backend(spec.backend)
    trace: tuple[tuple[float, float], ...] = ()
    say("LMI synthesis", 0.05)
    if spec.uod_search:
        syn, trace = level_mod.optimize_uod(spec, backend)
    else:
        syn = solve_da(spec, backend=backend)
    eta0 = 1.0
    P = eta0 * np.linalg.inv(syn.sol.Q)
    P = 0.5 * (P + P.T)
    loop = build_loop(syn, spec)
    lvl = LevelInfo(
        eta0=eta0,
        eta=eta0,
        samples=0,
        step=spec.level_step,
        stop="not run",
        uod_trace=trace,
    )
    if spec.enlarge:
        say("level enlargement (Alg. 3.2.1 part 2)", 0.3)
        eta, stop = level_mod.enlarge(
            loop,
            P,
            eta0,
            syn.model,
            spec.x_max,
            spec.samples,
            spec.level_step,
            np.random.default_rng(spec.seed),
            nest=spec.nest_within,
        )
        lvl = dataclasses.replace(lvl, eta=eta, samples=spec.samples, stop=stop)
    return Design.of(syn, spec, P, lvl, loop)


def verified(
    design: Design,
    progress: Progress | None = None,
    on_proof: Callable[[Design, Proof], None] | None = None,
    proof: Proof | None = None,
) -> Design:
    """The design of ``solved`` with its verification (``verify.verify``).

    Alg. 3.2.1 part 2 rests on samples: a counterexample the verification finds
    on the enlarged band lowers the level below it, and the lower level is
    verified afresh (docs/decisions.md §5.3, at most ``REPAIRS`` times).
    ``proof``: ``verify.prove`` of this very design, already made (it is not
    made again); ``on_proof`` gets each proof before its sampled checks.
    """
    syn, loop = design.synthesis, design.loop
    if syn is None or loop is None:
        raise ValueError("verified: the design lacks its synthesis (from solved)")
    if progress is not None:
        progress("verification", 0.5)
    eta0, lvl = design.level.eta0, design.level
    ver = verify_mod.verify(
        design,
        syn,
        loop,
        progress=progress,
        on_proof=_told(on_proof, design),
        proof=proof,
    )
    for _ in range(REPAIRS):
        if ver.counterexample is None or design.eta <= eta0:
            break
        xc = np.asarray(ver.counterexample)
        v_c = float(xc @ design.P @ xc)
        if not eta0 < v_c <= design.eta * (1 + 1e-9):
            break
        eta = max(eta0, eta0 + np.floor((v_c - eta0) / lvl.step - 1) * lvl.step)
        lvl = dataclasses.replace(
            lvl,
            eta=eta,
            stop=f"{lvl.stop}; lowered to {eta:.4g}: the verification found "
            f"a counterexample at V = {v_c:.4g}",
        )
        design = dataclasses.replace(design, eta=eta, level=lvl)
        ver = verify_mod.verify(
            design, syn, loop, progress=progress, on_proof=_told(on_proof, design)
        )
    return dataclasses.replace(design, verification=ver)


def _told(
    on_proof: Callable[[Design, Proof], None] | None, design: Design
) -> Callable[[Proof], None] | None:
    return None if on_proof is None else (lambda proof: on_proof(design, proof))
