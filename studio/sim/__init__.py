"""Closed-loop simulation: the loop, integrators, governed and switched runs.

Only the switched run is re-exported here; the other modules are imported by
their own names (``tsstudio.sim.loop``, ``.integrate``, ``.governed``).
"""

from tsstudio.sim.switched import composite_loop as composite_loop
from tsstudio.sim.switched import simulate_switched as simulate_switched

__all__ = ["composite_loop", "simulate_switched"]
