"""Rules panel: the rule base of a switched-RFS design (5.7)-(5.10) as a table
that can be read and edited.

The table is ``RuleBase.rows()`` as markdown; the edit box holds the same rows
as text, one rule a line ("f1 | Z S -> f2 | 1.0": current mode, one term per
input, next mode, weight). Apply parses the text through ``RuleBase.from_rows``
(``Session.set_rule_base``): a malformed rule shows the engine's message naming
its row and cell, the text stays in the box and the old rule base stays active.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import viser

from tsstudio.errors import SpecError

if TYPE_CHECKING:
    from tsstudio.panels.context import StudioContext

__all__ = ["RulesHandles", "build", "rows_text", "table"]


@dataclass
class RulesHandles:
    """The Rules panel's widgets."""

    table: viser.GuiMarkdownHandle
    text: viser.GuiTextHandle
    apply: viser.GuiButtonHandle
    status: viser.GuiMarkdownHandle


def rows_text(rule_base: Any) -> str:
    """The rows of a rule base as edit-box text, one rule a line."""
    lines = []
    for row in rule_base.rows():
        mode, *terms, then, weight = row
        lines.append(f"{mode} | {' '.join(terms)} -> {then} | {weight}")
    return "\n".join(lines)


def table(rule_base: Any) -> str:
    """Markdown table of a rule base: mode, one column per input, next, weight."""
    names = [p.name for p in rule_base.inputs]
    head = ["mode", *names, "→ next mode", "weight"]
    lines = [
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rule_base.rows()]
    terms = "; ".join(f"{p.name}: {', '.join(p.terms)}" for p in rule_base.inputs)
    lines += ["", f"modes: {', '.join(rule_base.modes)}; terms: {terms}"]
    return "\n".join(lines)


def build(gui: viser.GuiApi, ctx: StudioContext) -> RulesHandles | None:
    """The Rules panel, or None when the session has no rule base."""
    rb = ctx.session.rule_base
    if rb is None:
        return None
    with gui.add_folder("Rule base (RFS switching)"):
        md = gui.add_markdown(table(rb))
        text = gui.add_text(
            "Rules",
            initial_value=rows_text(rb),
            multiline=True,
            hint="one rule a line: mode | term term -> next mode | weight",
        )
        apply = gui.add_button("Apply rules")
        status = gui.add_markdown(f"{len(rb.rules)} rules active")

    @apply.on_click
    def _(_: viser.GuiEvent) -> None:
        try:
            new = ctx.session.set_rule_base(text.value)
        except SpecError as err:
            status.content = f"⚠ {err} (the previous rule base stays active)"
            ctx.notify("Invalid rule", str(err), "red")
            return
        md.content = table(new)
        status.content = f"{len(new.rules)} rules applied"
        ctx.settings_changed()

    return RulesHandles(md, text, apply, status)
