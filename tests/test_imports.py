"""The split by role: controllers/ is pure numpy (no mujoco, dm_control, rerun, mediapy)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

FORBIDDEN = {"mujoco", "dm_control", "rerun", "mediapy"}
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
