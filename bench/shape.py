"""The shape of the code, in the counts issue 22 asked for: branches on the kind of input (a domain or a user's
model), private names imported across modules, condition evaluators without a differential test, long functions,
long modules, string comparisons on `.kind`, and names defined in more than one module.

    python bench/shape.py            # every count, with the places it counts
    python bench/shape.py --brief    # the counts alone

Everything is read from the source with Python's `ast`; nothing is imported or run. What each count counts:

* fork: an expression that tests which kind of input a mission has. That is (a) a comparison with None of
  `encoded`, `model_file`, `model_fronts` or `prism_text` (an attribute or a local name), or of `.model` /
  `.domain` of a mission (`mission`, `m`, `<x>.mission`, `self` inside `class Mission`, or a local name
  assigned from one of those); (b) the truth of one of them used as a condition (if, while, a conditional
  expression, a comprehension's `if`, an operand of `and`/`or`); (c) `isinstance` with `EncodedModel`,
  `ModelFile` or `ModelFront`. A failed reading (`read.domain is None`: the front end's result when a domain
  has errors) is not a mission and not counted. Counted apart: the front end (amarlc/front/, where `uses`
  is read and the Mission gets a domain or a model), the two Source implementations
  (amarlc/pipeline/domain.py, amarlc/pipeline/model.py) and the one place that chooses between them
  (pipeline.source_of); and refusals, a test whose `if` only raises or returns a reason (code that takes
  domains only, such as the encoder, the search engine and the runner, refusing a user's model).
* private imports: `from amarlc... import _name` (a single leading underscore) in another module.
* evaluators: the functions that interpret a condition program (they compare a row's opcode with OP_AND,
  OP_OR or OP_NOT of amarlc.ir.cond_program) and the masks runtime's JSON evaluator (`Task` in
  amarlc/masks/pettingzoo.py, the runtime being a leaf); one without a differential test is one
  tests/test_cond_programs.py does not import.
* long functions: a function or method over 100 lines (from `def` to its last line, decorators left out).
* long modules: a module over 600 lines (physical lines).
* `.kind` comparisons: `x.kind == "..."`, `!=`, `in (...)`, `not in (...)` against string constants.
* collisions: a class name defined in more than one module; a top-level function named `prepare`.
"""

from __future__ import annotations

import argparse
import ast
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "amarlc"

FORK_ATTRIBUTES = {"encoded", "model_file", "model_fronts", "prism_text"}
MISSION_NAMES = {"mission", "m"}
FORK_TYPES = {"EncodedModel", "ModelFile", "ModelFront"}
SOURCE_IMPLEMENTATIONS = {"amarlc/pipeline/domain.py", "amarlc/pipeline/model.py"}
SOURCE_CHOICE = ("amarlc/pipeline/__init__.py", "source_of")
JSON_EVALUATORS = {"amarlc/masks/pettingzoo.py": ["Task"]}
DIFFERENTIAL_TEST = ROOT / "tests" / "test_cond_programs.py"
FUNCTION_LINES, MODULE_LINES = 100, 600


def modules() -> list[tuple[str, ast.Module, int]]:
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        out.append((path.relative_to(ROOT).as_posix(), ast.parse(text), len(text.splitlines())))
    return out


# --- the fork ------------------------------------------------------------------------------------------------


def _is_mission(node: ast.AST, in_mission_class: bool) -> bool:
    if isinstance(node, ast.Name):
        return node.id in MISSION_NAMES or (node.id == "self" and in_mission_class)
    return isinstance(node, ast.Attribute) and node.attr == "mission"


class _Fork(ast.NodeVisitor):
    """The fork's tests in one module, as (line, the expression's text, the enclosing function)."""

    def __init__(self, text: str):
        self.text = text
        self.found: list[tuple[int, str, str, bool]] = []
        self.function = "<module>"
        self.in_mission = False
        self.aliases: set[str] = set()  # local names assigned from a mission's .domain or .model
        self.guard = False  # inside the test of an `if` whose body only raises or returns a reason

    def _fork_expr(self, node: ast.AST) -> bool:
        if isinstance(node, ast.Attribute):
            if node.attr in FORK_ATTRIBUTES:
                return True
            return node.attr in ("model", "domain") and _is_mission(node.value, self.in_mission)
        return isinstance(node, ast.Name) and (node.id in FORK_ATTRIBUTES or node.id in self.aliases)

    def _add(self, node: ast.AST) -> None:
        self.found.append((node.lineno, ast.get_source_segment(self.text, node) or "", self.function, self.guard))

    def visit_ClassDef(self, node: ast.ClassDef) -> None:
        before = self.in_mission
        self.in_mission = node.name == "Mission"
        self.generic_visit(node)
        self.in_mission = before

    def visit_FunctionDef(self, node) -> None:
        before, aliases = self.function, self.aliases
        self.function, self.aliases = node.name, set()
        self.generic_visit(node)
        self.function, self.aliases = before, aliases

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_Assign(self, node: ast.Assign) -> None:
        value = node.value
        if isinstance(value, ast.Attribute) and value.attr in ("domain", "model") and \
                _is_mission(value.value, self.in_mission):
            self.aliases |= {t.id for t in node.targets if isinstance(t, ast.Name)}
        self.generic_visit(node)

    def visit_Compare(self, node: ast.Compare) -> None:
        sides = [node.left, *node.comparators]
        if any(isinstance(s, ast.Constant) and s.value is None for s in sides) and \
                any(self._fork_expr(s) for s in sides):
            self._add(node)
        self.generic_visit(node)

    def visit_Call(self, node: ast.Call) -> None:
        if isinstance(node.func, ast.Name) and node.func.id == "isinstance" and len(node.args) == 2:
            kinds = node.args[1].elts if isinstance(node.args[1], ast.Tuple) else [node.args[1]]
            names = {k.id if isinstance(k, ast.Name) else getattr(k, "attr", "") for k in kinds}
            if names & FORK_TYPES:
                self._add(node)
        self.generic_visit(node)

    def _truth(self, test: ast.AST) -> None:
        for t in (test.values if isinstance(test, ast.BoolOp) else [test]):
            t = t.operand if isinstance(t, ast.UnaryOp) and isinstance(t.op, ast.Not) else t
            if self._fork_expr(t):
                self._add(t)

    def visit_If(self, node: ast.If) -> None:
        body = node.body
        self.guard = len(body) == 1 and not node.orelse and (isinstance(body[0], ast.Raise) or (
            isinstance(body[0], ast.Return) and isinstance(body[0].value, ast.Constant)))
        self._truth(node.test)
        self.visit(node.test)
        self.guard = False
        for child in (*node.body, *node.orelse):
            self.visit(child)

    def visit_While(self, node) -> None:
        self._truth(node.test)
        self.generic_visit(node)

    visit_IfExp = visit_While

    def visit_BoolOp(self, node: ast.BoolOp) -> None:
        for v in node.values:
            if self._fork_expr(v):
                self._add(v)
        for v in node.values:
            self.visit(v)

    def visit_comprehension(self, node: ast.comprehension) -> None:
        for cond in node.ifs:
            self._truth(cond)
        self.generic_visit(node)


def fork(mods) -> dict[str, list[tuple[str, int, str, str]]]:
    out: dict[str, list] = {"front end": [], "the Source implementations": [], "choosing the Source": [],
                            "refusals (code for domains only, refusing a user's model)": [], "elsewhere": []}
    for path, tree, _ in mods:
        visitor = _Fork((ROOT / path).read_text(encoding="utf-8"))
        visitor.visit(tree)
        seen = set()
        for line, text, function, guard in visitor.found:
            if (line, text) in seen:  # a truth test inside `and` is met twice
                continue
            seen.add((line, text))
            if path.startswith("amarlc/front/"):
                where = "front end"
            elif path in SOURCE_IMPLEMENTATIONS:
                where = "the Source implementations"
            elif (path, function) == SOURCE_CHOICE:
                where = "choosing the Source"
            elif guard:
                where = "refusals (code for domains only, refusing a user's model)"
            else:
                where = "elsewhere"
            out[where].append((path, line, function, text))
    return out


# --- the other counts -----------------------------------------------------------------------------------------


def private_imports(mods) -> list[tuple[str, int, str]]:
    out = []
    for path, tree, _ in mods:
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith("amarlc")):
                for alias in node.names:
                    if alias.name.startswith("_") and not alias.name.startswith("__"):
                        out.append((path, node.lineno, f"{node.module}.{alias.name}"))
    return out


def evaluators(mods) -> list[tuple[str, str, bool]]:
    tested = DIFFERENTIAL_TEST.read_text(encoding="utf-8")
    tested_names = {a.asname or a.name for n in ast.walk(ast.parse(tested)) if isinstance(n, ast.ImportFrom)
                    for a in n.names}
    tested_names |= {n.attr for n in ast.walk(ast.parse(tested)) if isinstance(n, ast.Attribute)}
    out = []
    for path, tree, _ in mods:
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
                compared = {s.id for c in ast.walk(node) if isinstance(c, ast.Compare)
                            for s in (c.left, *c.comparators) if isinstance(s, ast.Name)}
                program = isinstance(node, ast.FunctionDef) and {"OP_AND", "OP_OR", "OP_NOT"} & compared
                if program or node.name in JSON_EVALUATORS.get(path, ()):
                    out.append((path, node.name, node.name in tested_names))
    # a function nested in another counts once: by its outermost evaluator
    return sorted(set(out))


def long_functions(mods) -> list[tuple[int, str]]:
    out = []
    for path, tree, _ in mods:
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > FUNCTION_LINES:
                    out.append((n, f"{path}:{node.lineno} {node.name}"))
    return sorted(out, reverse=True)


def long_modules(mods) -> list[tuple[int, str]]:
    return sorted(((n, path) for path, _, n in mods if n > MODULE_LINES), reverse=True)


def kind_comparisons(mods) -> list[tuple[str, int]]:
    def strings(node) -> bool:
        if isinstance(node, ast.Constant):
            return isinstance(node.value, str)
        return isinstance(node, (ast.Tuple, ast.List, ast.Set)) and node.elts and all(
            isinstance(e, ast.Constant) and isinstance(e.value, str) for e in node.elts)

    out = []
    for path, tree, _ in mods:
        for node in ast.walk(tree):
            if isinstance(node, ast.Compare) and len(node.ops) == 1 and \
                    isinstance(node.ops[0], (ast.Eq, ast.NotEq, ast.In, ast.NotIn)):
                a, b = node.left, node.comparators[0]
                if (isinstance(a, ast.Attribute) and a.attr == "kind" and strings(b)) or \
                        (isinstance(b, ast.Attribute) and b.attr == "kind" and strings(a)):
                    out.append((path, node.lineno))
    return out


def collisions(mods) -> tuple[dict[str, list[str]], list[str]]:
    classes: dict[str, list[str]] = defaultdict(list)
    prepares = []
    for path, tree, _ in mods:
        for node in tree.body:
            if isinstance(node, ast.ClassDef):
                classes[node.name].append(path)
            elif isinstance(node, ast.FunctionDef) and node.name == "prepare":
                prepares.append(path)
    return {k: v for k, v in sorted(classes.items()) if len(v) > 1}, prepares


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--brief", action="store_true", help="the counts alone")
    brief = parser.parse_args().brief
    mods = modules()

    def show(title: str, rows) -> None:
        rows = list(rows)
        print(f"{title}: {len(rows)}")
        if not brief:
            for row in rows:
                print(f"    {row}")

    forks = fork(mods)
    for where, rows in forks.items():
        show(f"branches on the domain/model fork, {where}",
             (f"{path}:{line} ({function}) {text}" for path, line, function, text in rows))
    show("private names imported across modules", (f"{p}:{line} {name}" for p, line, name in private_imports(mods)))
    evs = evaluators(mods)
    print(f"condition evaluators: {len(evs)}")
    show("condition evaluators without a differential test",
         (f"{path} {name}" for path, name, tested in evs if not tested))
    if not brief:
        for path, name, tested in evs:
            print(f"    (evaluator) {path} {name}{'' if tested else '  NOT TESTED'}")
    show(f"functions over {FUNCTION_LINES} lines", (f"{n:4d} {where}" for n, where in long_functions(mods)))
    show(f"modules over {MODULE_LINES} lines", (f"{n:4d} {path}" for n, path in long_modules(mods)))
    kinds = kind_comparisons(mods)
    print(f"string comparisons on .kind: {len(kinds)}")
    if not brief:
        per_file: dict[str, int] = defaultdict(int)
        for path, _ in kinds:
            per_file[path] += 1
        for path, n in sorted(per_file.items(), key=lambda x: -x[1]):
            print(f"    {n:3d} {path}")
    classes, prepares = collisions(mods)
    show("class names defined in more than one module", (f"{k}: {', '.join(v)}" for k, v in classes.items()))
    show("top-level functions named prepare", prepares)


if __name__ == "__main__":
    main()
