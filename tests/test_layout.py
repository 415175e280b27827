"""The layout of core/: packages by stage, imported in the pipeline's order, with no cycles.

Read from the source (every import, also those inside functions), so a cycle that only a
function-local import hides is found too.
"""

import ast
import pathlib

CORE = pathlib.Path(__file__).resolve().parent.parent / "core"
# what each package (or top-level module) may import besides itself; the pipeline is
# clip (io) -> tracks -> skeleton -> retarget, with the sample, the batch and the command line
# on top and the human model, the errors and the progress bar under everything
SHARED = {"body", "errors", "progress", "__init__"}
ALLOWED = {
    "body": {"errors"}, "errors": set(), "progress": set(), "__init__": {"body", "errors"},
    "io": {"body", "errors"},
    "tracks": {"io"},
    "skeleton": {"io"},
    "retarget": {"io"},
    "sample": {"io"},
    "batch": {"io", "tracks", "skeleton", "retarget"},
    "cli": {"io", "tracks", "skeleton", "retarget", "sample", "batch"},
    "__main__": {"cli"},
}


def _modules():
    """{dotted name under core: (path, is a package)}."""
    found = {}
    for path in CORE.rglob("*.py"):
        parts = list(path.relative_to(CORE).with_suffix("").parts)
        package = parts[-1] == "__init__"
        name = ".".join(parts[:-1] if package else parts)
        found[name or "__init__"] = (path, package)
    return found


def _imports(modules):
    """{module: set of core modules it imports}, resolving relative imports (and
    ``from . import x`` of a submodule)."""
    graph = {}
    for name, (path, package) in modules.items():
        here = [] if name == "__init__" else name.split(".")
        base = here if package else here[:-1]
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level:
                up = base[:len(base) - (node.level - 1)]
                target = ".".join(up + ([node.module] if node.module else []))
                for alias in node.names:
                    sub = f"{target}.{alias.name}" if target else alias.name
                    deps.add(sub if sub in modules else target or "__init__")
        graph[name] = {d for d in deps if d in modules and d != name}
    return graph


def test_core_imports_itself_only_relatively():
    for name, (path, _package) in _modules().items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            absolute = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                        [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level
                        else [])
            assert not [m for m in absolute if m.split(".")[0] in ("core", "bpy", "mathutils")], \
                f"{path}: {absolute}"


def test_no_import_cycles():
    graph = _imports(_modules())
    state = {}

    def visit(module, trail):
        state[module] = "open"
        for dep in sorted(graph[module]):
            assert state.get(dep) != "open", "import cycle: " + " -> ".join(trail + [dep])
            if dep not in state:
                visit(dep, trail + [dep])
        state[module] = "done"

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])


def test_each_stage_imports_only_what_comes_before_it():
    graph = _imports(_modules())
    for module, deps in graph.items():
        stage = module.split(".")[0]
        for dep in deps:
            other = dep.split(".")[0]
            if other == stage:
                continue
            assert other in ALLOWED[stage] | SHARED - {"__init__"}, f"core.{module} imports core.{dep}"
