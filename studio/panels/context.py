"""What the panels need of the studio: one client's GUI context, as a Protocol.

The panels never import the app (no import circle): ``tsstudio.app.StudioUI``
satisfies :class:`StudioContext`, and tests may pass anything else that does.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    import viser

    from tsstudio.compute import Compute
    from tsstudio.panels.progress import JobView
    from tsstudio.scene.da import DAScene
    from tsstudio.session import Session
    from tsstudio.sim.trace import Trace

__all__ = ["PlayerControl", "StudioContext"]


class PlayerControl(Protocol):
    """The animation player of a trace (play / pause / scrub / speed)."""

    playing: bool
    speed: float
    t: float
    trace: Trace | None
    """The trace being played (None before the first run)."""

    def toggle(self) -> None:
        """Play or pause."""

    def seek(self, t: float) -> None:
        """Show the frame at time ``t`` (s)."""


class StudioContext(Protocol):
    """One client's studio as the panels see it."""

    client: viser.ClientHandle
    """The browser client (its ``gui`` for modals)."""
    session: Session
    """The project state."""
    compute: Compute
    """The long work (jobs) and the numbers the panels show."""
    da: DAScene
    """The DA view in the client's scene."""
    player: PlayerControl
    gui_lock: threading.RLock
    """Held while handles are replaced (rebuilds) and while jobs update them."""
    solved_after: float | None
    """Seconds from Run to the DA in the scene (last synthesis)."""
    delete_modal: tuple[Any, ...] | None
    """The open "Delete project?" modal and its buttons (for tests)."""
    project_message: str
    """Shown in the Project panel's status line when it is rebuilt."""

    def job_view(self, name: str) -> JobView:
        """The GUI state of the job ``name`` ("synthesis", "simulation",
        "set-point run", "export"); it survives rebuilds of the panels."""
        ...

    def notify(self, title: str, body: str, color: str = "blue") -> None:
        """A notification in this client's browser."""
        ...

    def send_file(self, name: str, data: bytes) -> None:
        """A download in this client's browser."""
        ...

    def build(self) -> None:
        """Rebuild every panel from the session (after a project change)."""
        ...

    def choose(self, preset: str) -> None:
        """Load a preset and rebuild."""
        ...

    def settings_changed(self) -> None:
        """The spec changed: refresh the texts and the scene."""
        ...

    def refresh_scene(self) -> None:
        """Redraw the DA view from the session's design."""
        ...

    def camera(self, which: str) -> None:
        """Move the camera to a preset view ("DA", "Plant", "Both")."""
        ...

    def show_trace(self, trace: Trace) -> None:
        """Plot and animate a trace."""
        ...
