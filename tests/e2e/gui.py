"""What the browser tests do on the studio's GUI: tabs, number fields, readiness."""

from __future__ import annotations

__all__ = ["open_tab", "set_number", "wait_ready"]


def wait_ready(page) -> None:  # noqa: ANN001
    """The studio's GUI is built (tabs and the first tab's content are shown)."""
    page.get_by_role("tab", name="Design").wait_for()
    page.get_by_role("button", name="Apply limits").wait_for()


def open_tab(page, name: str) -> None:  # noqa: ANN001
    """Show a tab of the control panel (Model, Design, Run, View, Project)."""
    tab = page.get_by_role("tab", name=name, exact=True)
    if tab.get_attribute("aria-selected") != "true":
        tab.click()
    page.wait_for_function(
        "name => [...document.querySelectorAll('[role=tab]')].some("
        "t => t.textContent.trim() === name"
        " && t.getAttribute('aria-selected') === 'true')",
        arg=name,
    )


def set_number(page, label: str, value: str) -> None:  # noqa: ANN001
    """Type a value into a number field and leave it (viser sends it on blur)."""
    box = page.get_by_label(label, exact=True)
    box.fill(value)
    box.press("Tab")


def last_ui(studio):  # noqa: ANN001, ANN201
    """The newest browser session's UI (the page just opened)."""
    from tests.helpers import wait_for

    wait_for(lambda: len(studio.uis) > 0, timeout=30)
    return list(studio.uis.values())[-1]
