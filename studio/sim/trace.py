"""A simulated run (times, states, inputs, set points) as plain arrays."""

from __future__ import annotations

from dataclasses import dataclass

from tsstudio.arrays import Array

__all__ = ["Trace"]


@dataclass(frozen=True, slots=True)
class Trace:
    """A simulated run: t (K,), x (K, n_hat), u (K, m) plant input, v (K, m) command.

    With a governor also x_t (K, n_hat) the temporary set point, c (K,) its
    interpolation parameter and the governor's events (time, text). A switched
    run (Ch. 4-5) adds the mode, the applied blend weights and the switches.
    """

    t: Array
    x: Array
    u: Array
    v: Array
    state_names: tuple[str, ...]
    x_t: Array | None = None
    c: Array | None = None
    events: tuple[tuple[float, str], ...] = ()
    peaks: dict[str, Array] | None = None
    """Running maxima over every integration step: |x| (n_hat,), |u_dot| (m,)."""
    failure: str = ""
    """Why the integration stopped before ``t_end`` (empty: it reached it)."""
    mode: Array | None = None
    """(K,) int: the active controller (switched runs) or automaton mode per sample."""
    blend: Array | None = None
    """(K, zeta) float: the controller weights actually applied per sample (one-hot
    without smoothing; ramps (5.1)/(5.4); RFS weights (5.8)). During phase 1/2 of
    a bridged switch (5.1) the row sums to 1 - mu_bridge: the rest is the bridge."""
    mode_names: tuple[str, ...] = ()
    switches: tuple[tuple[float, int, int], ...] = ()
    """Every switch of the hard signal: (t, from, to)."""
