"""Project panel: new / open / save / save as / rename / delete, recent projects,
upload and download, undo / redo; stored designs compared and overlaid; export."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser

from tsstudio.errors import SpecError, TSStudioError
from tsstudio.panels.progress import JobControls, add_job_controls

if TYPE_CHECKING:
    from tsstudio.compute import Bundle
    from tsstudio.panels.context import StudioContext

__all__ = ["ProjectHandles", "build", "compare"]

NONE = "(none)"


@dataclass
class ProjectHandles:
    """The Project panel's widgets."""

    name: viser.GuiTextHandle
    new: viser.GuiButtonHandle
    save: viser.GuiButtonHandle
    save_as: viser.GuiButtonHandle
    rename: viser.GuiButtonHandle
    delete: viser.GuiButtonHandle
    recent: viser.GuiDropdownHandle
    open: viser.GuiButtonHandle
    upload: viser.GuiUploadButtonHandle
    download: viser.GuiButtonHandle
    undo: viser.GuiButtonHandle
    redo: viser.GuiButtonHandle
    status: viser.GuiMarkdownHandle
    design_name: viser.GuiTextHandle
    design_note: viser.GuiTextHandle
    store_design: viser.GuiButtonHandle
    a: viser.GuiDropdownHandle
    b: viser.GuiDropdownHandle
    overlay: viser.GuiCheckboxHandle
    table: viser.GuiMarkdownHandle
    export: viser.GuiButtonHandle
    export_cancel: viser.GuiButtonHandle
    export_progress: viser.GuiProgressBarHandle
    export_phase: viser.GuiMarkdownHandle
    export_result: viser.GuiMarkdownHandle

    @property
    def export_job(self) -> JobControls:
        """The export job's widgets (for the job view)."""
        return JobControls(
            self.export,
            self.export_cancel,
            self.export_progress,
            self.export_phase,
            self.export_result,
        )


def compare(stored: list) -> str:
    """Markdown table of stored designs side by side: det Q, eta, alpha, gains."""
    if not stored:
        return "no stored designs"
    head = "| | " + " | ".join(d.name for d in stored) + " |"
    sep = "|---|" + "---|" * len(stored)
    rows = [head, sep]
    for label, fn in (
        ("det Q", lambda r: f"{r.det_Q:.5g}"),
        ("η", lambda r: f"{r.eta:.4g}"),
        ("α", lambda r: f"{r.alpha:g}"),
        ("u_max", lambda r: f"{r.project.design.u_max}" if r.project else "—"),
        (
            "verdict",
            lambda r: (r.verification.verdict or "—") if r.verification else "—",
        ),
        ("F1", lambda r: "[" + ", ".join(f"{v:.3g}" for v in r.gains[0][0]) + "]"),
        ("note", None),
    ):
        cells = [(d.note or "—") if fn is None else fn(d.design) for d in stored]
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def build(gui: viser.GuiApi, ctx: StudioContext) -> ProjectHandles:
    """The Project panel: files, history, stored designs, export."""
    s = ctx.session
    names = tuple(s.store.names()) if s.store is not None else ()
    stored = tuple(d.name for d in s.stored) or (NONE,)
    name = gui.add_text("Project name", initial_value=s.name or "")
    with gui.add_folder("File", expand_by_default=True):
        new = gui.add_button("New")
        save = gui.add_button("Save")
        save_as = gui.add_button("Save as (name above)")
        rename = gui.add_button("Rename to name above")
        delete = gui.add_button("Delete…", color="red")
        recent = gui.add_dropdown(
            "Recent", options=names or (NONE,), initial_value=(names or (NONE,))[0]
        )
        open_ = gui.add_button("Open")
        upload = gui.add_upload_button("Upload project", mime_type="application/json")
        download = gui.add_button("Download project")
        undo = gui.add_button("Undo", disabled=not s.undo_stack)
        redo = gui.add_button("Redo", disabled=not s.redo_stack)
        status = gui.add_markdown(
            ctx.project_message or f"project: **{s.name or 'unsaved'}**"
        )
    with gui.add_folder("Stored designs", expand_by_default=True):
        design_name = gui.add_text("Design name", initial_value="")
        design_note = gui.add_text("Note", initial_value="")
        store_design = gui.add_button("Store current design")
        a = gui.add_dropdown("A", options=stored, initial_value=stored[0])
        b = gui.add_dropdown("B (overlay)", options=stored, initial_value=stored[-1])
        overlay = gui.add_checkbox("Overlay B on the scene", initial_value=False)
        table = gui.add_markdown(compare(s.stored))
        export = add_job_controls(gui, "Export bundle (zip)", "Cancel export")

    h = ProjectHandles(
        name,
        new,
        save,
        save_as,
        rename,
        delete,
        recent,
        open_,
        upload,
        download,
        undo,
        redo,
        status,
        design_name,
        design_note,
        store_design,
        a,
        b,
        overlay,
        table,
        export.run,
        export.cancel,
        export.progress,
        export.phase,
        export.result,
    )

    def guard(what: str, fn: Callable[[], str | None], rebuild: bool = False) -> None:
        try:
            msg = fn()
        except (TSStudioError, OSError) as err:  # OSError: a full or read-only store
            status.content = f"⚠ {err}"
            ctx.notify(f"{what} failed", str(err), "red")
            return
        if rebuild:
            ctx.project_message = msg or ""  # shown by the rebuilt panel
            ctx.build()
            ctx.project_message = ""
        else:
            status.content = msg or ""

    new.on_click(
        lambda _: guard(
            "New", lambda: (s.new_project(s.preset), "new project")[1], True
        )
    )
    save.on_click(
        lambda _: guard(
            "Save", lambda: f"saved as **{s.save(name.value or None)}**", True
        )
    )
    save_as.on_click(
        lambda _: guard("Save as", lambda: f"saved as **{s.save(name.value)}**", True)
    )
    rename.on_click(
        lambda _: guard(
            "Rename",
            lambda: (s.rename(name.value), f"renamed to **{s.name}**")[1],
            True,
        )
    )
    open_.on_click(
        lambda _: guard(
            "Open", lambda: (s.open(recent.value), f"opened **{s.name}**")[1], True
        )
    )
    undo.on_click(
        lambda _: guard(
            "Undo", lambda: "undone" if s.undo() else "nothing to undo", True
        )
    )
    redo.on_click(
        lambda _: guard(
            "Redo", lambda: "redone" if s.redo() else "nothing to redo", True
        )
    )

    @delete.on_click
    def _(_: viser.GuiEvent) -> None:
        if s.name is None:
            status.content = "⚠ project: not saved, nothing to delete"
            return
        with ctx.client.gui.add_modal(f"Delete project {s.name!r}?") as modal:
            ctx.client.gui.add_markdown(
                "Its last version stays in the store's history."
            )
            yes = ctx.client.gui.add_button("Delete", color="red")
            no = ctx.client.gui.add_button("Keep")
        ctx.delete_modal = (modal, yes, no)

        @yes.on_click
        def _(_: viser.GuiEvent) -> None:
            modal.close()
            guard("Delete", lambda: (s.delete(), "deleted")[1], True)

        @no.on_click
        def _(_: viser.GuiEvent) -> None:
            modal.close()

    @upload.on_upload
    def _(_: viser.GuiEvent) -> None:
        f = upload.value
        guard(
            "Upload",
            lambda: (s.upload(f.name, f.content), f"opened upload **{f.name}**")[1],
            True,
        )

    @download.on_click
    def _(_: viser.GuiEvent) -> None:
        fname, data = s.download()
        ctx.send_file(fname, data)
        status.content = f"download: {fname}"

    @store_design.on_click
    def _(_: viser.GuiEvent) -> None:
        guard(
            "Store design",
            lambda: (
                s.store_design(design_name.value, design_note.value),
                f"stored **{design_name.value}**",
            )[1],
            True,
        )

    def overlay_changed(_: viser.GuiEvent) -> None:
        for slot, pick in (("A", a), ("B", b)):
            if overlay.value and pick.value != NONE:
                try:
                    d = s.stored_design(pick.value).design
                except SpecError as err:
                    status.content = f"⚠ {err}"
                    return
                ctx.da.overlay(slot, d.P, float(d.eta), pick.value)
            else:
                ctx.da.overlay(slot, None, 0.0, "")

    for w in (overlay, a, b):
        w.on_update(overlay_changed)

    view = ctx.job_view("export")
    view.bind(export)

    def exported(bundle: Bundle) -> str:
        ctx.send_file(bundle.filename, bundle.data)
        view.set_result(f"bundle exported: {bundle.filename}")
        return "done"

    @export.run.on_click
    def _(_: viser.GuiEvent) -> None:
        try:
            view.run(
                lambda p, done, err: ctx.compute.start_export(
                    on_progress=p, on_done=done, on_error=err
                ),
                exported,
            )
        except SpecError as err:
            view.set_phase(f"⚠ {err}")

    @export.cancel.on_click
    def _(_: viser.GuiEvent) -> None:
        view.cancel()

    return h
