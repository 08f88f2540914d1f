"""The core's layout: one folder per family, lower families never importing higher ones, no cycles."""

import ast
from pathlib import Path

import pytest

CORE = Path(__file__).resolve().parent.parent / "pca_blend" / "core"

# Lowest first: a module may import its own family and the families before it.
FAMILIES = ("", "rotations", "motion", "gait", "align", "cleanup", "method", "io")


def _module_name(path: Path) -> str:
    parts = path.relative_to(CORE).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _family(module: str) -> str:
    head = module.split(".")[0]
    return head if head in FAMILIES else ""


def _core_imports(path: Path) -> set[str]:
    """Core modules that a module imports (relative or absolute), wherever the import stands."""
    module = _module_name(path)
    package = module.split(".")[:-1] if path.name != "__init__.py" else module.split(".")
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)] if node.level > 1 else package
                target = ".".join([*base, node.module] if node.module else base)
            elif (node.module or "").startswith("pca_blend.core"):
                target = node.module[len("pca_blend.core"):].lstrip(".")
            else:
                continue
            names = [alias.name for alias in node.names]
            # "from . import x" or "from .family import module" names modules, not symbols.
            for name in names:
                candidate = f"{target}.{name}" if target else name
                found.add(candidate if (CORE / (candidate.replace(".", "/") + ".py")).exists() else target)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("pca_blend.core."):
                    found.add(alias.name[len("pca_blend.core."):])
    return {name for name in found if name}


MODULES = {_module_name(path): _core_imports(path) for path in sorted(CORE.rglob("*.py"))}


def test_every_module_of_the_core_lives_in_a_family_folder_or_is_shared():
    loose = [name for name in MODULES if "." not in name and name not in ("", "errors", "progress", "blas", *FAMILIES)]
    assert loose == []


@pytest.mark.parametrize("module", sorted(MODULES))
def test_a_module_imports_only_its_own_family_and_lower_ones(module):
    rank = FAMILIES.index(_family(module))
    higher = sorted(name for name in MODULES[module] if FAMILIES.index(_family(name)) > rank)
    assert higher == [], f"{module} imports higher families: {higher}"


def test_the_core_modules_import_one_another_without_a_cycle():
    graph = {name: {target for target in targets if target in MODULES and target != name}
             for name, targets in MODULES.items()}
    done, path = set(), []

    def visit(name):
        if name in path:
            raise AssertionError("import cycle: " + " -> ".join(path[path.index(name):] + [name]))
        if name in done:
            return
        path.append(name)
        for target in sorted(graph[name]):
            visit(target)
        path.pop()
        done.add(name)

    for name in sorted(graph):
        visit(name)
