"""Imports run one way (DESIGN.md, "Layout"): pipelines.app -> pipelines -> assets -> skillbank;
skillbank imports neither dagster, assets nor pipelines; skillbank's packages import one
another without a cycle. Read from the source (every import, also those inside functions;
not those only for type checkers), so nothing needs to be imported to check it."""

import ast

from skillbank.home import REPO_ROOT

ROOTS = ("skillbank", "assets", "pipelines")


def _modules() -> dict[str, ast.Module]:
    out = {}
    for root in ROOTS:
        for path in (REPO_ROOT / root).rglob("*.py"):
            parts = path.relative_to(REPO_ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = ast.parse(path.read_text(), str(path))
    return out


def _imports(tree: ast.Module) -> set[str]:
    """Every module named by an import, lazy ones included, ``if TYPE_CHECKING:`` left out."""
    found: set[str] = set()

    def visit(node):
        if isinstance(node, ast.If) and getattr(node.test, "id", getattr(node.test, "attr", None)) == "TYPE_CHECKING":
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)  # `from package import module`
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return found


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {
        name: {m for m in _imports(tree) if m in modules and m != name}
        | {m for m in _imports(tree) if m.split(".")[0] == "dagster"}
        for name, tree in modules.items()
    }


def _group(module: str) -> str:
    """A package of skillbank (skillbank.review), or the top-level module (skillbank.io)."""
    return ".".join(module.split(".")[:2])


def test_imports_run_one_way():
    wrong = []
    for module, imported in _graph().items():
        for other in imported:
            top = other.split(".")[0]
            if module.startswith("skillbank") and top in ("dagster", "assets", "pipelines"):
                wrong.append(f"{module} imports {other}")
            if module.startswith("assets") and top == "pipelines":
                wrong.append(f"{module} imports {other}")
            if (
                module.startswith("pipelines")
                and not module.startswith("pipelines.app")
                and other.startswith("pipelines.app")
            ):
                wrong.append(f"{module} (the code location) imports {other} (the application)")
    assert not wrong, wrong


def test_skillbank_packages_import_one_another_without_a_cycle():
    edges: dict[str, set[str]] = {}
    for module, imported in _graph().items():
        if module.startswith("skillbank."):
            edges.setdefault(_group(module), set()).update(
                _group(o) for o in imported if o.startswith("skillbank.") and _group(o) != _group(module)
            )
    state: dict[str, str] = {}

    def cycle_from(group, path):
        state[group] = "open"
        for other in sorted(edges.get(group, ())):
            if state.get(other) == "open":
                return path[path.index(other) :] + [other]
            if other not in state and (found := cycle_from(other, path + [other])):
                return found
        state[group] = "done"
        return None

    for group in sorted(edges):
        if group not in state:
            found = cycle_from(group, [group])
            assert found is None, " -> ".join(found)
