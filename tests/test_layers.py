"""The floors of the package (docs/architecture.md): each floor imports only from the floors
below it, no module takes a private name from another, and the layout stays findable (small
folders, few loose modules, thin commands, one name per class, nothing read from tests/)."""
from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "granforce"

BASE = ("errors", "genome", "inputs")
# a floor -> the floors it may import from (besides its own and the root's __version__)
BELOW: dict[str, tuple[str, ...]] = {
    "errors": (),
    "genome": ("errors",),
    "inputs": ("errors",),
    "dem": BASE,
    "thermal": BASE,
    "search": BASE,
    "vibration": BASE + ("dem",),
    "design": BASE + ("dem", "thermal", "search", "vibration"),
    "experiments": BASE + ("dem", "design"),
    "config": BASE + ("dem", "thermal", "search", "vibration", "design", "experiments"),
    "io": BASE + ("dem", "thermal", "search", "vibration", "design", "experiments", "config"),
    "plots": BASE + ("dem", "thermal", "search", "vibration", "design", "experiments", "config", "io"),
    "pipeline": BASE + ("dem", "thermal", "search", "vibration", "design", "experiments", "config", "io", "plots"),
    "reproduce": BASE + ("dem", "thermal", "search", "vibration", "design", "experiments", "config", "io", "plots",
                         "pipeline"),
    "cli": BASE + ("dem", "thermal", "search", "vibration", "design", "experiments", "config", "io", "plots",
                   "pipeline", "reproduce"),
}
MAX_MODULES = 15          # of one folder's own, cli/ excepted (one module a command)
MAX_LOOSE = 6             # modules at granforce/'s top
MAX_COMMAND_LINES = 80    # of one function in cli/


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        yield path, ast.parse(path.read_text(encoding="utf-8"))


def _floor(path: Path) -> str | None:
    rel = path.relative_to(PACKAGE)
    if len(rel.parts) == 1:
        return None if rel.stem in ("__init__", "__main__") else rel.stem
    return rel.parts[0]


def _module_name(path: Path) -> str:
    parts = ("granforce",) + path.relative_to(PACKAGE).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(tree):
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node, node.module
        elif isinstance(node, ast.Import):
            for a in node.names:
                yield node, a.name


def test_no_import_runs_up_the_floors():
    assert set(BELOW) >= {_floor(p) for p, _ in _modules()} - {None}, "a floor without a rule"
    up = []
    for path, tree in _modules():
        floor = _floor(path)
        if floor is None:
            continue
        allowed = (floor,) + BELOW[floor]
        for _, module in _imports(tree):
            parts = module.split(".")
            if parts[0] != "granforce" or len(parts) == 1:
                continue
            if parts[1] not in allowed:
                up.append(f"{path.relative_to(PACKAGE)} ({floor}) imports {module}")
    assert not up, up


def test_no_private_name_crosses_a_module():
    private = []
    for path, tree in _modules():
        here = _module_name(path)
        for node, module in _imports(tree):
            if not module.startswith("granforce") or module == here or not isinstance(node, ast.ImportFrom):
                continue
            for a in node.names:
                if a.name.startswith("_") and not a.name.startswith("__"):
                    private.append(f"{path.relative_to(PACKAGE)} takes {module}.{a.name}")
        # a module imported under a name, then a private attribute of it
        aliases = {}
        for node, module in _imports(tree):
            if module.startswith("granforce") and isinstance(node, ast.ImportFrom):
                for a in node.names:
                    aliases[a.asname or a.name] = f"{module}.{a.name}"
            elif module.startswith("granforce") and isinstance(node, ast.Import):
                for a in node.names:
                    if a.asname:
                        aliases[a.asname] = a.name
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases
                    and node.attr.startswith("_") and not node.attr.startswith("__")):
                private.append(f"{path.relative_to(PACKAGE)} takes {aliases[node.value.id]}.{node.attr}")
    assert not private, private


def test_the_layout_stays_findable():
    own = defaultdict(int)
    for path in PACKAGE.rglob("*.py"):
        if path.name != "__init__.py":
            own[path.parent.relative_to(PACKAGE)] += 1
    crowded = {str(d): n for d, n in own.items() if str(d) not in (".", "cli") and n > MAX_MODULES}
    assert not crowded, crowded
    loose = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(loose) <= MAX_LOOSE, loose


def test_commands_are_thin():
    long = []
    for path in sorted((PACKAGE / "cli").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_COMMAND_LINES:
                    long.append(f"cli/{path.name}:{node.name} {n} lines")
    assert not long, long


def test_one_name_per_class():
    where = defaultdict(list)
    for path, tree in _modules():
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef):
                where[node.name].append(str(path.relative_to(PACKAGE)))
    twice = {name: paths for name, paths in where.items() if len(paths) > 1}
    assert not twice, twice


def test_the_package_reads_nothing_under_tests():
    readers = []
    for path, tree in _modules():
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in ("tests", "tests/data"):
                readers.append(str(path.relative_to(PACKAGE)))
            elif isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value.startswith("tests/"):
                readers.append(f"{path.relative_to(PACKAGE)}: {node.value}")
    assert not readers, readers


def test_no_module_shadows_a_builtin():
    import builtins

    shadows = [str(p.relative_to(PACKAGE)) for p, _ in _modules() if p.stem in dir(builtins)]
    assert not shadows, shadows
