"""A real studio on 127.0.0.1 (port read back) and Chromium driven by Playwright."""

from __future__ import annotations

import pytest
import viser._client_autobuild

from tests.browser import CHROMIUM_FLAGS, chromium_path
from tests.e2e.gui import wait_ready


def serve_studio(tmp_path_factory, **kw):  # noqa: ANN001, ANN201
    """A studio on 127.0.0.1 (port 0: read back) with a fresh store, the client
    build patched out; ``kw`` go to ``Studio`` (e.g. ``workers=0``: the runs go
    in the GUI's job thread). A generator for module fixtures."""
    from tsstudio.app import Studio
    from tsstudio.storage.store import Store

    mp = pytest.MonkeyPatch()
    mp.setattr(viser._client_autobuild, "ensure_client_is_built", lambda: None)
    store = Store(tmp_path_factory.mktemp("store"))
    st = Studio(host="127.0.0.1", port=0, store=store, **kw)
    yield st
    st.stop()
    mp.undo()


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    from tsstudio.presets import get_preset

    spec = get_preset("pendulum/exp-1").spec.replace(mc_runs=300, samples=20_000)
    yield from serve_studio(tmp_path_factory, spec=spec)


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        br = p.chromium.launch(
            executable_path=chromium_path(), args=list(CHROMIUM_FLAGS)
        )
        yield br
        br.close()


@pytest.fixture
def page(browser, studio):
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    pg = ctx.new_page()
    pg.set_default_timeout(30_000)
    pg.goto(f"http://127.0.0.1:{studio.port}/")
    wait_ready(pg)
    yield pg
    ctx.close()
