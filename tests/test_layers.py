"""The import graph has layers (docs/architecture.md, "Layers"): no import runs back up, no two modules import
each other. Imports are read from the source (``ast``), lazy and type-only ones included, since each one
is a dependency a reader has to follow."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "cfpred"


def layers() -> dict[str, int]:
    """Each layer's modules and packages by name, with the layer's rank (0: the top), from the architecture page."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    section = text.split("## Layers", 1)[1].split("\n## ", 1)[0]
    ranks: dict[str, int] = {}
    for rank, item in enumerate(re.findall(r"^\d+\. (.*(?:\n {3,}.*)*)", section, re.MULTILINE)):
        for name in re.findall(r"`(cfpred[\w.]*)`", item.split(":", 1)[0]):
            ranks[name] = rank
    return ranks


def module_name(path: Path) -> str:
    """``cfpred.x.y`` of a source file (a package by its ``__init__``)."""
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> list[tuple[str, int]]:
    """The cfpred modules (or names in them) ``path`` imports, with their lines."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = package.split(".")[: len(package.split(".")) - node.level + 1] if node.level else []
            target = ".".join([*base, node.module] if node.module else base)
            found += [(f"{target}.{alias.name}", node.lineno) for alias in node.names]
        elif isinstance(node, ast.Import):
            found += [(alias.name, node.lineno) for alias in node.names]
    return [(target, line) for target, line in found if target.startswith("cfpred.")]


def rank_of(name: str, ranks: dict[str, int]) -> int | None:
    """The layer of a module or of a name in one: its longest prefix in ``ranks``."""
    parts = name.split(".")
    for end in range(len(parts), 0, -1):
        if ".".join(parts[:end]) in ranks:
            return ranks[".".join(parts[:end])]
    return None


MODULES = {module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}


def resolve(target: str) -> str | None:
    """The module an import reaches: ``target`` itself, or the module that holds the imported name."""
    return target if target in MODULES else target.rsplit(".", 1)[0] if target.rsplit(".", 1)[0] in MODULES else None


def test_every_module_has_a_layer():
    ranks = layers()
    homeless = [name for name in MODULES if name != "cfpred" and rank_of(name, ranks) is None]
    assert not homeless, f"add these to the layers in docs/architecture.md: {homeless}"


def test_no_import_runs_back_up():
    ranks = layers()
    upward = [
        f"{name} line {line}: {target}"
        for name, path in MODULES.items()
        if name != "cfpred" and (own := rank_of(name, ranks)) is not None
        for target, line in imports(path)
        if (rank := rank_of(target, ranks)) is not None and rank < own
    ]
    assert not upward, f"imports from a layer above the importer's own: {upward}"


def test_no_two_modules_import_each_other():
    graph = {name: {resolve(t) for t, _ in imports(path)} - {None, name} for name, path in MODULES.items()}
    circles = []
    for name, targets in graph.items():
        seen, frontier = set(), list(targets)
        while frontier:
            current = frontier.pop()
            if current == name:
                circles.append(name)
                break
            if current not in seen:
                seen.add(current)
                frontier.extend(graph.get(current, ()))
    assert not circles, f"these modules reach themselves through their imports: {sorted(circles)}"


def test_the_layers_are_read_from_the_page():
    ranks = layers()
    assert ranks["cfpred.cli"] < ranks["cfpred.rl"] < ranks["cfpred.robot"] < ranks["cfpred.sim"] < ranks["cfpred.task"]
