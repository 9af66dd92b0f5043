"""Projects in the browser: save, reload, reopen, undo, redo, download, upload."""

from __future__ import annotations

import json
from pathlib import Path

from tests.e2e.gui import open_tab, wait_ready
from tests.helpers import wait_for


def _set_number(page, label: str, value: str) -> None:
    box = page.get_by_label(label, exact=True)
    box.fill(value)
    box.press("Tab")


def _apply_u_max(page, value: str) -> None:
    open_tab(page, "Model")
    _set_number(page, "u_max [V]", value)
    page.get_by_role("button", name="Apply limits").click()
    page.get_by_text("limits applied").wait_for()


def _text_input(page, label: str):
    """viser's text inputs do not link their label (for= differs): go by layout."""
    return page.locator(
        f"xpath=//label[normalize-space()='{label}']"
        "/ancestor::div[contains(@class,'mantine-Flex-root')][1]//input"
    )


def _open_project_folder(page) -> None:
    if not page.get_by_role("button", name="Save as (name above)").is_visible():
        open_tab(page, "Project")
    page.get_by_role("button", name="Save as (name above)").wait_for()


def _u_max(page) -> str:
    return page.get_by_label("u_max [V]", exact=True).input_value()


def test_save_reload_reopen_undo_redo_download_upload(page, studio, tmp_path):
    _apply_u_max(page, "11")
    _open_project_folder(page)
    name = _text_input(page, "Project name")
    name.fill("e2e-demo")
    name.press("Tab")
    page.get_by_role("button", name="Save as (name above)").click()
    page.get_by_text("saved as").wait_for()
    assert "e2e-demo" in studio.store.names()

    # reload the page: a new session; reopen the project from the recent list
    page.reload()
    wait_ready(page)
    assert _u_max(page) == "16"
    _open_project_folder(page)
    page.get_by_role("combobox", name="Recent").click()
    page.get_by_role("option", name="e2e-demo", exact=True).click()
    page.get_by_role("button", name="Open", exact=True).click()
    page.get_by_text("opened").wait_for()
    wait_for(lambda: _u_max(page) == "11", timeout=15)

    # undo and redo a change
    _apply_u_max(page, "9")
    _open_project_folder(page)
    page.get_by_role("button", name="Undo", exact=True).click()
    wait_for(lambda: _u_max(page) == "11", timeout=15)
    _open_project_folder(page)
    page.get_by_role("button", name="Redo", exact=True).click()
    wait_for(lambda: _u_max(page) == "9", timeout=15)

    # download the project file
    _open_project_folder(page)
    with page.expect_download() as dl:
        page.get_by_role("button", name="Download project").click()
    data = json.loads(Path(dl.value.path()).read_bytes())
    assert data["design"]["u_max"] == [9.0] and data["schema_version"] == 2

    # upload an edited copy: the studio opens it
    data["design"]["u_max"] = [7.0]
    f = tmp_path / "edited.tsproj.json"
    f.write_text(json.dumps(data))
    page.locator("input[type=file]").first.set_input_files(str(f))
    page.get_by_text("opened upload").wait_for()
    wait_for(lambda: _u_max(page) == "7", timeout=15)
    assert "edited" in studio.store.names()

    # a malformed upload shows its message and changes nothing
    bad = tmp_path / "bad.json"
    bad.write_text(
        '{"schema_version": 2, "preset": "pendulum/exp-1", "design": {"u_max": [-1]}}'
    )
    _open_project_folder(page)
    page.locator("input[type=file]").first.set_input_files(str(bad))
    page.get_by_text("u_max[0] = -1").first.wait_for()
    assert _u_max(page) == "7"
