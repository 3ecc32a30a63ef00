"""The layers, checked on the source: the CLI is the only top layer, plugins stand alone, imports go one way.

Every ``import`` and ``from … import`` statement counts, at module level or inside a function (a function-level
import is still a dependency, only a later one); ``from package import submodule`` depends on the submodule.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: The source folders and the package each is imported as: the Mitsuba plugins are the repository's ``plugins/``
#: (the project's layout), imported as ``harness.plugins`` (the link ``harness/plugins``, which ``rglob`` does
#: not follow: each module is counted once).
PACKAGES = {"harness": "harness", "plugins": "harness.plugins"}


def module_name(path: Path) -> str:
    folder, *parts = path.relative_to(ROOT).with_suffix("").parts
    if parts and parts[-1] == "__init__":
        parts.pop()
    return ".".join([PACKAGES[folder], *parts])


def modules() -> dict[str, Path]:
    return {module_name(p): p for folder in PACKAGES for p in sorted((ROOT / folder).rglob("*.py"))}


def imports_of(name: str, path: Path, known: set[str]) -> set[str]:
    """The project modules ``name`` imports (an imported name that is a module counts as that module)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            # ``from pkg import sub`` depends on the submodule, ``from pkg.mod import f`` on pkg.mod (a package's
            # own __init__ running first is Python's mechanics, not a dependency of the importer).
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base for alias in node.names]
        else:
            continue
        for target in targets:
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


def graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods)
    return {name: imports_of(name, path, known) for name, path in mods.items()}


def long_cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components (Tarjan) of more than two modules: each holds a cycle through three
    or more."""
    index, low, on_stack, stack, components = {}, {}, set(), [], []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            components.append(component)

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return sorted(sorted(c) for c in components if len(c) > 2)


def is_cli(name: str) -> bool:
    return name == "harness.cli" or name.startswith("harness.cli.")


#: Modules outside the CLI that may write to stdout/stderr, and why: the signal handler's last word before the
#: process ends; the warning display the CLI and worker processes install; a script's ``__main__`` block.
MAY_PRINT = {"harness.interrupts", "harness.errors", "harness.report.screenshot"}



#: The README's picture, bottom up: (layer, its rank within the layers, module prefixes). A module may import its
#: own rank and below. The core has its data flow's order: each stage reads only those before it; the two
#: renderers are siblings (neither imports the other), with the plugins and the record of the machine that the
#: Mitsuba side configures.
LAYERS = (
    ("the model", 0, ("harness.registry",)),
    ("leaves", 1, ("harness", "harness.vocabulary", "harness.errors", "harness.jsonio", "harness.figures",
                   "harness.text", "harness.paths", "harness.interrupts", "harness.atomic", "harness.bundled",
                   "harness.progress")),
    ("core: scene", 2, ("harness.scene",)),
    ("core: plan", 3, ("harness.plan",)),
    ("core: oracle", 4, ("harness.shading",)),
    ("core: rasterizer", 5, ("harness.raster",)),
    ("core: mitsuba", 5, ("harness.mitsuba", "harness.plugins", "harness.environment")),
    ("core: images", 6, ("harness.imageio",)),
    ("core: metrics", 7, ("harness.metrics",)),
    ("applications", 8, ("harness.demo", "harness.report", "harness.analysis", "harness.sweep", "harness.stability",
                         "harness.inverse", "harness.export", "harness.validate", "harness.testing",
                         "harness.pytest_plugin", "harness.refs", "harness.executors", "harness.bench")),
    ("command line", 9, ("harness.cli",)),
)


def layer_of(name: str) -> tuple[str, int]:
    """The layer of module ``name``: the one with its longest matching prefix."""
    best = max(((prefix, layer, rank) for layer, rank, prefixes in LAYERS for prefix in prefixes
                if name == prefix or name.startswith(prefix + ".")), key=lambda t: len(t[0]), default=None)
    assert best is not None, f"{name} is in no layer of the README's picture"
    return best[1], best[2]


def layer_violations(edges: dict[str, set[str]]) -> list[str]:
    """Each import of a higher layer, or of a sibling of the same rank: ``"a (layer) -> b (layer)"``."""
    found = []
    for name, deps in sorted(edges.items()):
        layer, rank = layer_of(name)
        for dep in sorted(deps):
            dep_layer, dep_rank = layer_of(dep)
            if dep_rank > rank or (dep_rank == rank and dep_layer != layer):
                found.append(f"{name} ({layer}) -> {dep} ({dep_layer})")
    return found


def test_every_module_imports_only_its_layer_and_those_below():
    assert layer_violations(graph()) == []


def test_the_readmes_picture_names_every_package_and_module_of_the_layers():
    text = (ROOT / "README.md").read_text()
    picture = text[text.index("## Architecture"):text.index("## Commands")]
    names = {name.split(".")[1] for name in modules() if name.startswith("harness.")}
    for package in ("harness.raster", "harness.refs", "harness.plugins"):
        names |= {name.rpartition(".")[2] for name in modules() if name.startswith(package + ".")}
    missing = sorted(name for name in names if not name.startswith("_") and not re.search(rf"\b{name}\b", picture))
    assert missing == []


def test_no_module_outside_the_cli_package_imports_the_cli():
    offenders = {name: sorted(d for d in deps if is_cli(d)) for name, deps in graph().items() if not is_cli(name)}
    assert {k: v for k, v in offenders.items() if v} == {}


def test_plugins_import_nothing_from_the_harness_but_the_registry():
    offenders = {name: sorted(d for d in deps if d.startswith("harness") and not d.startswith("harness.plugins")
                              and d not in ("harness", "harness.registry"))
                 for name, deps in graph().items() if name.startswith("harness.plugins")}
    assert {k: v for k, v in offenders.items() if v} == {}


#: The harness modules that may import ``harness.plugins``: the Mitsuba layer, and the applications that load
#: Mitsuba scenes.
PLUGIN_USERS = ("harness.mitsuba", "harness.inverse.optimize", "harness.stability.backends")


def test_only_the_mitsuba_layer_and_the_applications_that_load_scenes_import_plugins():
    offenders = {name: sorted(d for d in deps if d == "harness.plugins" or d.startswith("harness.plugins."))
                 for name, deps in graph().items()
                 if not name.startswith("harness.plugins")
                 and not any(name == u or name.startswith(f"{u}.") for u in PLUGIN_USERS)}
    assert {k: v for k, v in offenders.items() if v} == {}


def test_the_atomic_writes_import_nothing_of_the_harness():
    assert {d for d in graph()["harness.atomic"] if d.startswith("harness")} == set()


def test_the_import_graph_has_no_cycle_longer_than_two_modules():
    assert long_cycles(graph()) == []


def test_the_render_plan_depends_on_the_scene_model_only():
    assert graph()["harness.plan"] <= {"harness.scene.model", "harness.vocabulary", "harness.errors"}


def test_libraries_do_not_print():
    printing = set()
    for name, path in modules().items():
        if is_cli(name) or name in MAY_PRINT:
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "print":
                printing.add(f"{name}:{node.lineno}")
    assert sorted(printing) == []


# -- the checks can fail ---------------------------------------------------------------------------------------

def test_a_three_module_cycle_is_found_and_a_two_module_one_is_allowed():
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"e"}, "e": {"d"}, "f": {"a"}}
    assert long_cycles(edges) == [["a", "b", "c"]]


def test_an_import_of_a_higher_layer_or_a_sibling_renderer_is_found():
    edges = {"harness.scene.model": {"harness.plan", "harness.registry"}, "harness.raster.render": {"harness.mitsuba"},
             "harness.registry": set(), "harness.metrics.compare": {"harness.imageio"}}
    assert layer_violations(edges) == ["harness.raster.render (core: rasterizer) -> harness.mitsuba (core: mitsuba)",
                                       "harness.scene.model (core: scene) -> harness.plan (core: plan)"]


def test_function_level_and_relative_imports_count(tmp_path):
    source = tmp_path / "mod.py"
    source.write_text("import harness.x\n"
                      "def f():\n"
                      "    from harness.cli import console\n"
                      "    from .y import thing\n")
    known = {"harness", "harness.x", "harness.y", "harness.cli", "harness.cli.console", "harness.mod"}
    assert imports_of("harness.mod", source, known) == {"harness.x", "harness.cli.console", "harness.y"}


def test_the_package_docstring_maps_every_module_and_subpackage():
    import harness

    top = {name.split(".")[1] for name in modules() if name.startswith("harness.")}
    missing = sorted(name for name in top if f":mod:`harness.{name}`" not in harness.__doc__)
    assert missing == []
