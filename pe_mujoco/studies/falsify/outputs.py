"""What a falsification writes: the worst case as a replayable scenario TOML, the
convergence plot, and the re-evaluation of the worst candidates with the run service.

The TOML writer covers what a scenario holds (tables one level deep, numbers, strings,
booleans, lists): floats are written with ``repr``, which round-trips exactly, so ``pe-mujoco
run worst.toml`` simulates the very scenario the search evaluated.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"cannot write {v!r} to TOML")
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):  # inline table (a friction patch)
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise ValueError(f"cannot write {type(v).__name__} to TOML")


def scenario_toml(scenario, header: str = "") -> str:
    """TOML text of a resolved Scenario (None fields left out: they take their defaults)."""
    d = scenario.to_dict()
    lines = [f"# {h}" for h in header.splitlines()] if header else []
    tables = {}
    for k, v in d.items():
        if isinstance(v, dict):
            tables[k] = v
        elif v is not None:
            lines.append(f"{k} = {_toml_value(v)}")
    for k, tbl in tables.items():
        items = [(kk, vv) for kk, vv in tbl.items() if vv is not None]
        if not items and k != "mujoco":
            continue
        lines.append("")
        lines.append(f"[{k}]")
        lines.extend(f"{kk} = {_toml_value(vv)}" for kk, vv in items)
    return "\n".join(lines) + "\n"


def convergence_plot(curves: dict[str, np.ndarray], path: Path, title: str, ylabel: str):
    """Best robustness found against evaluations, one line per search ({label: best-so-far})."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for label, y in curves.items():
        y = np.asarray(y, dtype=float)
        ax.plot(np.arange(1, y.size + 1), y, label=label, lw=1.6)
    ax.axhline(0.0, color="k", lw=0.8, ls=":")
    ax.set_xlabel("evaluations")
    ax.set_ylabel(f"best robustness ({ylabel})")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
