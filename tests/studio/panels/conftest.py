"""Headless viser: a real server on port 0, the client autobuild patched out."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest
import viser
import viser._client_autobuild

from tests.helpers import wait_for


@dataclass
class HeadlessClient:
    """What StudioUI needs of a client, on the server's shared GUI and scene."""

    gui: viser.GuiApi
    scene: viser.SceneApi
    camera: object = None
    notes: list[tuple[str, str, str]] = field(default_factory=list)
    downloads: list[tuple[str, bytes]] = field(default_factory=list)

    def send_file_download(self, name: str, content: bytes, **_: object) -> None:
        self.downloads.append((name, content))

    def add_notification(
        self, title: str, body: str, color: str = "blue", **_: object
    ) -> None:
        self.notes.append((title, body, color))


class _Camera:
    position = (0.0, 0.0, 0.0)
    look_at = (0.0, 0.0, 0.0)


@pytest.fixture
def server(monkeypatch):
    monkeypatch.setattr(viser._client_autobuild, "ensure_client_is_built", lambda: None)
    srv = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield srv
    srv.stop()


@pytest.fixture
def store(tmp_path):
    from tsstudio.storage.store import Store

    return Store(tmp_path / "store")


@pytest.fixture
def make_ui(server, store):
    from tsstudio.app import StudioUI
    from tsstudio.session import Session

    made = []

    def make(preset: str = "pendulum/exp-1", **spec_changes):
        s = Session(preset, store=store)
        if spec_changes:
            s.spec = s.spec.replace(**spec_changes)
        client = HeadlessClient(server.gui, server.scene, _Camera())
        ui = StudioUI(client, s)
        made.append(ui)
        return ui

    yield make
    for ui in made:
        ui.close()


@pytest.fixture
def designed(make_ui):
    """A pendulum studio with a (quick) synthesised design."""
    ui = make_ui(mc_runs=20, samples=1_000)
    ui.synthesis.run.value = True
    wait_for(lambda: ui.session.design is not None and not ui.compute.jobs.busy())
    # the job's result reaches the GUI (its notification) before the test goes on
    wait_for(lambda: any(n[0].startswith("Synthesis") for n in ui.client.notes))
    return ui
