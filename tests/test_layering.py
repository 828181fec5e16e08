"""No module imports from a package above it, and packages on one floor import each other one way only."""

import ast
import sys
from pathlib import Path

import tornadodrone

PACKAGE = Path(tornadodrone.__file__).parent

# Floors, top first: a module may import from its own floor or below, never above.
FLOORS = [
    {"cli", "bench", "__main__", "gym_envs", "progress"},
    {"policy", "evaluation", "ekf", "link", "report", "sweep", "calibration"},
    {"env", "profiles", "errors", "runfolder", "outdir", "paths", "jsonfile"},
]
FLOOR = {unit: k for k, units in enumerate(FLOORS) for unit in units}


def unit_of(module: str) -> str:
    """``tornadodrone.env.world`` -> ``env``; ``tornadodrone.cli`` -> ``cli``."""
    return module.split(".")[1]


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path) -> set[str]:
    """Every tornadodrone module ``path`` imports, at the top or inside functions."""
    found, here = set(), module_name(path)
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against this module's package
                base = here.split(".")[: len(here.split(".")) - node.level + (path.name == "__init__.py")]
                target = ".".join([*base, node.module] if node.module else base)
            else:
                target = node.module or ""
            found.add(target)
            found |= {f"{target}.{a.name}" for a in node.names if target == "tornadodrone"}
    return {m for m in found if m.startswith("tornadodrone.")}


def unit_graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        if module_name(path) == "tornadodrone":
            continue
        src = unit_of(module_name(path))
        graph.setdefault(src, set()).update(unit_of(m) for m in imports_of(path) if unit_of(m) != src)
    return graph


def test_every_package_has_a_floor():
    assert set(unit_graph()) <= set(FLOOR), f"place {set(unit_graph()) - set(FLOOR)} in FLOORS"


def upward(graph: dict[str, set[str]]) -> list[str]:
    return sorted(f"{src} -> {dst}" for src, dsts in graph.items() for dst in dsts if FLOOR[dst] < FLOOR[src])


def test_no_import_runs_up_a_floor():
    assert not upward(unit_graph()), f"imports from a package above: {upward(unit_graph())}"


def test_packages_import_each_other_one_way_only():
    graph = unit_graph()
    state: dict[str, str] = {}

    def visit(unit: str, trail: list[str]) -> None:
        if state.get(unit) == "done":
            return
        assert state.get(unit) != "open", f"import cycle: {' -> '.join([*trail, unit])}"
        state[unit] = "open"
        for dst in sorted(graph.get(unit, ())):
            visit(dst, [*trail, unit])
        state[unit] = "done"

    for unit in sorted(graph):
        visit(unit, [])


def test_the_checker_sees_an_upward_import(tmp_path, monkeypatch):
    bad = PACKAGE / "env" / "observation.py"
    text = bad.read_text() + "\nfrom tornadodrone.evaluation.runner import Controller  # noqa\n"
    fake = tmp_path / "tornadodrone" / "env" / "observation.py"
    fake.parent.mkdir(parents=True)
    fake.write_text(text)
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", tmp_path / "tornadodrone")
    assert "tornadodrone.evaluation.runner" in imports_of(fake)
    assert upward(unit_graph()) == ["env -> evaluation"]
