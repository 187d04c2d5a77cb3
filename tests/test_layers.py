"""The package's layers (docs/design.md): no module imports one above it, lazily or not, and no two
packages of one layer import each other.  An AST walk over every module of src/sgim, so a function-level
``from ..report import x`` counts as much as a top-level one."""

from __future__ import annotations

import ast
from pathlib import Path

import sgim

ROOT = Path(sgim.__file__).parent

LAYERS = [
    ["spaces", "competence", "config", "files"],
    ["envs"],
    ["memory", "interest", "procedures", "strategies", "teachers", "hierarchy", "statistics"],
    ["learner", "batch"],
    ["chime"],
    ["algorithms"],
    ["evaluation"],
    ["store"],
    ["report"],
    ["experiments"],
    ["cli", "__main__"],
]
LEVEL = {unit: i for i, units in enumerate(LAYERS) for unit in units}


def _unit(module: str) -> str:
    """The layer unit of a dotted module name inside sgim: its first component (a package or a module)."""
    return module.split(".")[0]


def _imports(path: Path) -> list[tuple[str, int]]:
    """(imported sgim module relative to the package, line) of every import in ``path``."""
    rel = path.relative_to(ROOT).with_suffix("")
    package = list(rel.parts[:-1]) if rel.name != "__init__" else list(rel.parts[:-1])
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)] if node.level > 1 else package
                target = base + (node.module.split(".") if node.module else [])
                if not target:      # "from . import x" at the package root: x is the unit
                    found += [(alias.name, node.lineno) for alias in node.names]
                    continue
                if node.module is None:
                    found += [(".".join(target + [alias.name]), node.lineno) for alias in node.names]
                else:
                    found.append((".".join(target), node.lineno))
            elif node.module and node.module.split(".")[0] == "sgim":
                found.append((node.module.partition(".")[2] or "__init__", node.lineno))
        elif isinstance(node, ast.Import):
            found += [(a.name.partition(".")[2], node.lineno) for a in node.names if a.name.split(".")[0] == "sgim"]
    return [(m, line) for m, line in found if m]


def _modules() -> list[Path]:
    return sorted(p for p in ROOT.rglob("*.py") if p.relative_to(ROOT).parts[0] != "__init__.py")


def test_every_unit_has_a_layer():
    units = {_unit(".".join(p.relative_to(ROOT).with_suffix("").parts)) for p in _modules()} - {"__init__"}
    assert units <= set(LEVEL), f"modules without a layer in tests/test_layers.py: {sorted(units - set(LEVEL))}"


def test_no_module_imports_a_layer_above_it():
    upward = []
    for path in _modules():
        rel = path.relative_to(ROOT)
        if rel.parts == ("__init__.py",):
            continue                      # the package root re-exports the public names (lazily)
        here = _unit(".".join(rel.with_suffix("").parts))
        for module, line in _imports(path):
            there = _unit(module)
            if there in LEVEL and LEVEL[there] > LEVEL[here]:
                upward.append(f"{rel}:{line} ({here}, layer {LEVEL[here]}) imports {module} (layer {LEVEL[there]})")
    assert not upward, "upward imports:\n" + "\n".join(upward)


def test_no_two_units_import_each_other():
    edges = set()
    for path in _modules():
        rel = path.relative_to(ROOT)
        if rel.parts == ("__init__.py",):
            continue
        here = _unit(".".join(rel.with_suffix("").parts))
        edges |= {(here, _unit(m)) for m, _ in _imports(path) if _unit(m) != here and _unit(m) in LEVEL}
    cycles = sorted(f"{a} <-> {b}" for a, b in edges if (b, a) in edges and a < b)
    assert not cycles, f"units importing each other: {cycles}"
