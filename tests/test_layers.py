"""Dependencies point one way: every import inside the project (module level or inside a
function) goes to a module of the same or a lower layer, and the imports form no cycle.

The layers, lowest first (README, "Architecture"):

0. errors, checks, io, compute, theory, mc (the Numba kernels)
1. geometry and the Monte Carlo computes (excluded_volume, entanglement, packing, study)
2. postprocess (readers, fits, figures, reports): uses layers 0-1 only
3. store (the job model), liggghts (decks, runner, stages), mujoco (the second engine), sweep, variants
4. campaign (specs, tasks, drivers, reports), and postprocess.campaign_data (a campaign's finished
   runs as the study scripts read them)
5. the command line (cli_args, cli, column_cli, campaign_cli)
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LAYERS = [
    ("dem.errors", "dem.checks", "dem.io", "dem.compute", "dem.theory", "dem.mc"),
    ("dem.geometry", "dem.excluded_volume", "dem.entanglement", "dem.packing", "dem.study"),
    ("postprocess",),
    ("dem.store", "dem.liggghts", "dem.mujoco", "dem.sweep", "dem.variants"),
    ("dem.campaign", "postprocess.campaign_data"),
    ("dem.cli_args", "dem.cli", "dem.column_cli", "dem.campaign_cli"),
]


def _modules() -> dict[str, Path]:
    out = {}
    for package in ("dem", "postprocess"):
        for path in (ROOT / package).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _layer(module: str) -> int | None:
    """The layer of ``module`` (the longest prefix that names it decides); None for the bare
    package ``dem`` (its __init__ holds only the version)."""
    matches = [(len(p), k) for k, prefixes in enumerate(LAYERS) for p in prefixes
               if module == p or module.startswith(p + ".")]
    return max(matches)[1] if matches else None


def _imports(name: str, path: Path, modules: dict) -> set[str]:
    """The project modules ``name`` imports anywhere in its source (``from . import x`` counts as
    importing the module x)."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            mod = ".".join(base + ([node.module] if node.module else []))
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in modules else mod for a in node.names]
        else:
            continue
        for t in targets:
            while t not in modules and "." in t:
                t = t.rsplit(".", 1)[0]
            if t in modules and t != name and t != "dem":
                out.add(t)
    return out


def test_every_module_has_a_layer():
    assert [m for m in _modules() if m != "dem" and _layer(m) is None] == []


def test_imports_point_down_or_sideways():
    modules = _modules()
    upward = [f"{name} (layer {_layer(name)}) imports {t} (layer {_layer(t)})"
              for name, path in sorted(modules.items()) if name != "dem"
              for t in sorted(_imports(name, path, modules)) if _layer(t) > _layer(name)]
    assert upward == []


def test_imports_form_no_cycle():
    modules = _modules()
    graph = {name: _imports(name, path, modules) for name, path in modules.items() if name != "dem"}
    # a package's __init__ re-exporting its own modules is not a cycle of the modules
    graph = {n: {t for t in deps if not n.startswith(t + ".")} for n, deps in graph.items()}
    state, cycles = {}, []

    def visit(node, stack):
        state[node] = "open"
        for t in sorted(graph.get(node, ())):
            if state.get(t) == "open":
                cycles.append(" -> ".join(stack[stack.index(t):] + [t]))
            elif t not in state:
                visit(t, stack + [t])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert cycles == []


def test_the_checker_sees_an_upward_import(tmp_path):
    """The checker itself: an import of the campaign layer from the geometry is caught."""
    path = tmp_path / "geometry.py"
    path.write_text("def f():\n    from .campaign import spec\n")
    modules = {**_modules(), "dem.geometry": path}
    assert _imports("dem.geometry", path, modules) == {"dem.campaign.spec"}
    assert _layer("dem.campaign.spec") > _layer("dem.geometry")
