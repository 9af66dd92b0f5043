"""A real studio on 127.0.0.1 (port read back) and Chromium driven by Playwright."""

from __future__ import annotations

import pytest
import viser._client_autobuild

from tests.browser import CHROMIUM_FLAGS, chromium_path
from tests.e2e.gui import wait_ready


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    from tsstudio.app import Studio
    from tsstudio.presets import get_preset
    from tsstudio.storage.store import Store

    mp = pytest.MonkeyPatch()
    mp.setattr(viser._client_autobuild, "ensure_client_is_built", lambda: None)
    spec = get_preset("pendulum/exp-1").spec.replace(mc_runs=300, samples=20_000)
    store = Store(tmp_path_factory.mktemp("store"))
    st = Studio(host="127.0.0.1", port=0, spec=spec, store=store)
    yield st
    st.stop()
    mp.undo()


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
