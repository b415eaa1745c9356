"""docs/design.md's table of who imports whom is what the code does: each layer imports exactly the layers its
row names (read from the import graph import-linter checks, built by grimp), every module of the package is in
one row, and the rows are in the order of pyproject.toml's layers contract."""

from __future__ import annotations

import re
import tomllib

import grimp
import pytest
from helpers import ROOT

DESIGN = ROOT / "docs" / "design.md"


def _rows() -> list[tuple[list[str], str]]:
    """The table's rows: the layer cell's names and the 'may import' cell's text."""
    text = DESIGN.read_text(encoding="utf-8")
    table = text[text.index("| layer | may import |"):].split("\n\n")[0]
    rows = []
    for line in table.splitlines()[2:]:
        layer, imports = [c.strip() for c in line.strip().strip("|").split("|", 1)]
        rows.append((re.findall(r"`([^`]+)`", layer), imports.strip(" |")))
    return rows


def _claimed(cell: str) -> set[str]:
    """The layers a 'may import' cell names: its first clause, parentheses left out; 'base' for the base row."""
    while "(" in cell:
        cell = re.sub(r"\([^()]*\)", "", cell)
    first = cell.split(";")[0]
    names = set(re.findall(r"`([^`]+)`", first))
    if re.search(r"\bbase\b", first):
        names.add("base")
    return names


@pytest.fixture(scope="module")
def layers():
    """Each row's layers (the base row as 'base'), what each claims, and the graph's imports between rows."""
    rows = _rows()
    row_of: dict[str, str] = {}  # top-level module or package -> its row's name
    names, claims = [], {}
    for members, imports in rows:
        name = "base" if imports.startswith("each other") else members[0]
        names.append(name)
        claims[name] = imports
        for m in members:
            row_of[m] = name
    graph = grimp.build_graph("amarlc", include_external_packages=False)

    def row(module: str) -> str:
        top = module.split(".")[1] if "." in module else "amarlc"
        assert top in row_of, f"{module} is in no row of docs/design.md's import table"
        return row_of[top]

    actual: dict[str, set[str]] = {n: set() for n in names}
    for m in graph.modules:
        for imported in graph.find_modules_directly_imported_by(m):
            a, b = row(m), row(imported)
            if a != b:
                actual[a].add(b)
    return names, claims, actual, row_of


def test_each_layer_imports_exactly_what_its_row_says(layers):
    names, claims, actual, row_of = layers
    for name in names:
        cell = claims[name]
        if cell.startswith("each other"):
            assert actual[name] == set(), f"base imports {actual[name]}"
        elif cell.startswith("everything below"):
            below = set(names[names.index(name) + 1:])
            assert actual[name] <= below, f"{name} imports {actual[name] - below}, which are not below it"
        else:
            claimed = {row_of.get(n, n) for n in _claimed(cell)}
            assert actual[name] == claimed, (f"{name}: the table says {sorted(claimed)}, the code imports "
                                             f"{sorted(actual[name])}")


def test_the_rows_are_in_the_order_of_the_layers_contract(layers):
    names = layers[0]
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    contract = next(c for c in config["tool"]["importlinter"]["contracts"] if c["type"] == "layers")
    order = []
    for layer in contract["layers"]:
        first = re.split(r"[|:]", layer)[0].strip().removeprefix("amarlc.")
        order.append("base" if first == "diagnostics" else first)
    assert [n for n in names if n in order] == order
