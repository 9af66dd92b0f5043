"""The house rules of the layout (README, "A short tour"), checked on the source.

- the engine (model, lmi, synthesis, setpoint, sim, tracking, the shared modules
  and plants) imports neither viser nor the I/O layer nor the GUI;
- no import circle anywhere in the package, counting imports inside functions and
  under ``TYPE_CHECKING`` (they are circles all the same, only hidden);
- every package folder is installed (pyproject's explicit package list).
"""

from __future__ import annotations

import ast
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = {
    "tsstudio": ROOT / "studio",
    "tsstudio.plants": ROOT / "plants",
    "tsstudio.storage": ROOT / "storage",
}
ENGINE_PACKAGES = ("model", "lmi", "synthesis", "setpoint", "sim", "tracking")
ENGINE_SHARED = ("arrays", "errors", "ellipsoid", "presets", "cluster")
GUI = ("app", "session", "compute", "jobs", "panels", "scene", "cli")


def _modules() -> dict[str, Path]:
    out: dict[str, Path] = {}
    for prefix, folder in FOLDERS.items():
        for path in sorted(folder.rglob("*.py")):
            rel = path.relative_to(folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            name = ".".join([prefix, *parts]) if parts else prefix
            if prefix == "tsstudio" and parts and parts[0] in ("plants", "storage"):
                continue
            out[name] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """Every module of the package that ``name`` imports, wherever the import is."""
    tree = ast.parse(path.read_text())
    is_pkg = path.name == "__init__.py"
    found: set[str] = set()
    for node in ast.walk(tree):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")
                base = base[: len(base) - node.level + (1 if is_pkg else 0)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            # a name is a submodule, or else something the module ``mod`` defines
            targets = [
                f"{mod}.{a.name}" if f"{mod}.{a.name}" in MODULES else mod
                for a in node.names
            ]
        for t in targets:  # every imported name: a submodule or its package
            while t and t not in MODULES:
                t = t.rpartition(".")[0]
            if t and t != name:
                found.add(t)
    return found


def _third_party(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            out.add(node.module.split(".")[0])
    return out


def _is_engine(name: str) -> bool:
    parts = name.split(".")
    if parts[:2] == ["tsstudio", "plants"]:
        return True
    return len(parts) > 1 and (parts[1] in ENGINE_PACKAGES or parts[1] in ENGINE_SHARED)


def test_engine_imports_no_gui_no_storage_no_viser():
    engine = [m for m in MODULES if _is_engine(m)]
    assert len(engine) >= 25  # the engine really was found
    bad = []
    for m in engine:
        for dep in _imports(m, MODULES[m]):
            parts = dep.split(".")
            if parts[:2] == ["tsstudio", "storage"] or (
                len(parts) > 1 and parts[1] in GUI
            ):
                bad.append(f"{m} imports {dep}")
        if {"viser", "storage", "plants", "studio"} & _third_party(MODULES[m]):
            bad.append(f"{m} imports viser or a bare top-level name")
    assert bad == []


def test_no_import_circle():
    graph = {m: _imports(m, p) for m, p in MODULES.items()}
    # Tarjan's strongly connected components
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    circles: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                circles.append(sorted(comp))

    sys.setrecursionlimit(10_000)
    for v in graph:
        if v not in index:
            visit(v)
    assert circles == []
    # the checker sees an edge that exists (it can fail)
    assert "tsstudio.synthesis.solve" in graph["tsstudio.synthesis.pipeline"]


def test_engine_loads_without_viser_in_a_fresh_interpreter():
    engine = sorted(m for m in MODULES if _is_engine(m))
    code = (
        "import importlib, sys\n"
        f"for m in {engine!r}:\n"
        "    importlib.import_module(m)\n"
        "bad = sorted(k for k in sys.modules if k.split('.')[0] == 'viser'\n"
        "             or k.startswith('tsstudio.storage') or k == 'tsstudio.app')\n"
        "print(len(bad), bad)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip() == "0 []"


def test_every_package_folder_is_installed():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    folders = {m for m, p in MODULES.items() if p.name == "__init__.py"}
    assert folders == listed
