"""The floors of the package: the physics core and the models under it import nothing from the
floors above them (configs, files and figures, the commands, the searches that drive them)."""
from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "granforce"
ABOVE = ("granforce.config", "granforce.config_friction", "granforce.config_thermal", "granforce.io",
         "granforce.cli", "granforce.simulate", "granforce.report", "granforce.bench", "granforce.executor",
         "granforce.evo", "granforce.enumerate", "granforce.friction_search", "granforce.ramp")
FLOORS = {
    "dem": ABOVE + ("granforce.vib",),   # the core: the response analysis sits on it, not under it
    # the response analysis and its gate search, which is a problem of granforce.evo's
    "vib": tuple(b for b in ABOVE if b != "granforce.evo"),
    "law": ABOVE,
    "photo": ABOVE,
    "thermal": ABOVE,
    "mcdm": ABOVE,
}
# The adapter from a config to a gate search: evo/run.py asks vib/search for it, and a move
# to the config's floor waits for that caller.
KNOWN = {("vib/search.py", "granforce.config")}


def _imports(path: Path):
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module
        elif isinstance(node, ast.Import):
            yield from (a.name for a in node.names)


def test_no_import_runs_up_the_floors():
    up = []
    for floor, banned in FLOORS.items():
        for path in sorted((PACKAGE / floor).rglob("*.py")):
            rel = str(path.relative_to(PACKAGE))
            for module in _imports(path):
                if any(module == b or module.startswith(b + ".") for b in banned) and (rel, module) not in KNOWN:
                    up.append(f"{rel} imports {module}")
    assert not up, up
