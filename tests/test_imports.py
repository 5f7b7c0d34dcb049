"""The split by role: controllers/ is pure numpy (no mujoco, dm_control, rerun, mediapy, numba)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

FORBIDDEN = {"mujoco", "dm_control", "rerun", "mediapy", "numba"}
ROOT = Path(__file__).resolve().parents[1]


def test_controllers_source_imports_no_simulation_packages():
    bad = []
    for f in sorted((ROOT / "controllers").glob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            bad += [f"{f.name}: {n}" for n in names if n.split(".")[0] in FORBIDDEN]
    assert not bad, bad


def test_importing_controllers_loads_no_simulation_package():
    code = (
        "import sys, controllers, controllers.angles, controllers.pursuit, controllers.evasion, "
        "controllers.bounds, controllers.conditions, controllers.strategies, "
        "controllers.baselines, controllers.wheels; "
        f"print(sorted(m for m in sys.modules if m.split('.')[0] in {sorted(FORBIDDEN)!r}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def _package_import_graph(package: str = "pe_mujoco") -> dict[str, set[str]]:
    """{module: modules of ``package`` it imports}, at top level or inside functions (a lazy
    import is still a dependency). ``from pe_mujoco import x`` counts as pe_mujoco.x; the
    package's own ``__init__`` is left out (every submodule import passes through it)."""
    root = ROOT / package
    mods = {}
    for f in sorted(root.rglob("*.py")):
        parts = f.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        mods[name] = f
    graph: dict[str, set[str]] = {}
    for name, f in mods.items():
        pkg = name if f.name == "__init__.py" else name.rsplit(".", 1)[0]
        deps: set[str] = set()
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name in mods}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                    base = ".".join(up + ([node.module] if node.module else []))
                for a in node.names:
                    sub = f"{base}.{a.name}"
                    deps.add(sub if sub in mods else base)
        graph[name] = {d for d in deps if d in mods and d != package and d != name}
    return graph


def test_no_import_cycle_inside_pe_mujoco():
    """Modules form a DAG: a lower layer never reaches back to a higher one (e.g. the CLI
    and the report both call the run service; neither imports the other)."""
    graph = _package_import_graph()
    assert (
        "pe_mujoco.cli.main" in graph and "pe_mujoco.spec.scenarios" in graph
    )  # the walk found them
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    cycles = []

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                cycles.append(" -> ".join(path[path.index(d) :] + [m, d]) if d in path else d)
            elif d not in state:
                visit(d, path + [m])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [])
    assert not cycles, cycles


#: The floors of pe_mujoco/, lowest first (README "Layout"). A module may import its own
#: package and any lower floor; engines and theory share a floor and never import each other
#: (an engine makes trajectories and physical metrics, the theory judges them).
LAYERS = {
    "pe_mujoco.spec": 1,
    "pe_mujoco.engines": 2,
    "pe_mujoco.theory": 2,
    "pe_mujoco.outputs": 3,
    "pe_mujoco.studies": 4,
    "pe_mujoco.cli": 5,
}


def _layer_of(module: str) -> str:
    for pkg in LAYERS:
        if module == pkg or module.startswith(pkg + "."):
            return pkg
    raise AssertionError(f"{module} is in no layer: add its package to LAYERS (and the README)")


def test_every_module_lives_in_one_layer_package():
    graph = _package_import_graph()
    top = sorted(m for m in graph if m.count(".") == 1 and m not in LAYERS)
    assert not top, f"modules on pe_mujoco/'s landing, outside every layer: {top}"
    for m in graph:
        if m != "pe_mujoco":  # the package's facade (load, __version__) stands above the house
            _layer_of(m)


def test_imports_only_go_down_the_layers():
    """Every import, at top level or inside a function, goes to the module's own layer
    package or a lower floor; none goes up, and none goes sideways between engines and theory."""
    bad = []
    for m, deps in sorted(_package_import_graph().items()):
        if m == "pe_mujoco":
            continue
        here = _layer_of(m)
        for d in sorted(deps):
            there = _layer_of(d)
            if there != here and LAYERS[there] >= LAYERS[here]:
                bad.append(f"{m} -> {d} ({here} may not import {there})")
    assert not bad, "\n".join(bad)
