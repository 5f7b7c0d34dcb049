"""``pe-mujoco report DIR``: Markdown tables and PNG plots of a sweep's results table.

Writes ``DIR/report/report.md`` and, where the sweep varies the parameter, these figures
(matplotlib, Agg):

    friction.png       capture rate and capture time / T2 (or capture time where T2 is not
                       available) against floor friction, a line per (model, law)
    limits.png         pursuit: capture rate and capture time against the wheel-speed and
                       torque limits, a line per saturation policy
    evasion_limits.png evasion: min range / rho_min and breach rate against the same limits,
                       a line per saturation policy
    globality.png      capture time over (delta0, gamma0), one panel per (model, law);
                       crosses: not captured
    laws.png           capture rate and median capture time per law and opponent
    axis_<key>.png     any other numeric swept key: capture rate (pursuit) or min range /
                       rho_min (evasion) against it

Each table row aggregates the episodes of one group: n, capture rate, median capture time,
median capture time / T2, breach rate, median min range / rho_min, median peak slip, mean
saturation fraction, and the number of failed (error/diverged) episodes.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pe_mujoco.spec.metrics import PHYSICAL_METRICS
from pe_mujoco.studies.sweep import read_results

FAILED = ("error", "diverged")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _med(x) -> float:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.median(x)) if x.size else math.nan


def _mean(x) -> float:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.mean(x)) if x.size else math.nan


def _fmt(v) -> str:
    if isinstance(v, float):
        if math.isnan(v):
            return "–"
        return f"{v:.3g}"
    return str(v)


def _max(col, mask) -> float:
    """Largest finite value of a contact-plausibility column over ``mask`` (NaN if none)."""
    if col is None:
        return math.nan
    x = np.asarray(col, dtype=float)[mask]
    x = x[np.isfinite(x)]
    return float(x.max()) if x.size else math.nan


def _implausible(cols: dict, n: int) -> np.ndarray:
    """Rows whose MuJoCo contact left the plausibility envelope (older tables: none)."""
    col = cols.get("implausible")
    if col is None:
        return np.zeros(n, dtype=bool)
    return np.array([isinstance(v, str) and v != "" for v in col], dtype=bool)


def summarize_groups(cols: dict, by: list[str], mask=None) -> list[dict]:
    """One aggregate dict per distinct value combination of the ``by`` columns."""
    n = len(cols["episode_id"])
    mask = np.ones(n, dtype=bool) if mask is None else mask
    keys = sorted({tuple(cols[b][i] for b in by) for i in np.flatnonzero(mask)}, key=str)
    out = []
    for key in keys:
        m = mask.copy()
        for b, v in zip(by, key, strict=True):
            m &= cols[b] == v
        # implausible contact (pe_mujoco.engines.mujoco.plausibility) is flagged like a failed run
        bad_contact = _implausible(cols, n)
        ok = m & ~np.isin(cols["status"], FAILED) & ~bad_contact
        cap = cols["captured"][ok]
        out.append(
            {
                **dict(zip(by, key, strict=True)),
                "n": int(m.sum()),
                "capture rate": float(cap.mean()) if cap.size else math.nan,
                "capture time (s)": _med(cols["capture_time"][ok]),
                "T / T2": _med(cols["capture_time_ratio"][ok]),
                "breach rate": float(cols["safety_breached"][ok].mean()) if ok.any() else math.nan,
                "min range / rho_min": _med(cols["min_range_ratio"][ok]),
                # every registered physical metric: peaks as medians, fractions as means
                **{
                    f"{name} ({mt.unit})": (_mean if mt.reduce == "fraction" else _med)(
                        cols[name][ok]
                    )
                    for name, mt in PHYSICAL_METRICS.items()
                    if name in cols
                },
                "unloaded (max)": _max(cols.get("unloaded_fraction"), m),
                "wheel load / static (max)": _max(cols.get("peak_wheel_load_ratio"), m),
                "failed": int((m & ~ok & ~bad_contact).sum()),
                "implausible": int((m & bad_contact).sum()),
            }
        )
    return out


def guarantee_rows(cols: dict, by: list[str]) -> list[dict]:
    """Guarantees kept per group of ``by``: the share of episodes where the theorem applies
    and, per guarantee, 'kept/decided' (episodes with ``<g>_holds`` 1 / not empty) and the
    median signed margin (SI; where the theorem does not apply, the comparison's)."""
    from pe_mujoco.theory.guarantees import GUARANTEES

    names = [g for g in dict.fromkeys(GUARANTEES["pursuit"] + GUARANTEES["evasion"])
             if f"{g}_margin" in cols and np.isfinite(cols[f"{g}_margin"]).any()]  # fmt: skip
    n = len(cols["episode_id"])
    keys = sorted({tuple(cols[b][i] for b in by) for i in range(n)}, key=str)
    out = []
    for key in keys:
        m = np.ones(n, dtype=bool)
        for b, v in zip(by, key, strict=True):
            m &= cols[b] == v
        row = {**dict(zip(by, key, strict=True)), "n": int(m.sum()),
               "theorem applies": _mean(cols["theorem_applies"][m])}  # fmt: skip
        if "counterexamples" in cols:
            ce = cols["counterexamples"][m]
            fin = np.isfinite(ce)
            row["counterexamples"] = (
                f"{int(ce[fin].sum())} in {int(fin.sum())}" if fin.any() else "not measured"
            )
        for g in names:
            h = cols[f"{g}_holds"][m]
            dec = np.isfinite(h)
            row[f"{g} kept"] = f"{int((h[dec] == 1).sum())}/{int(dec.sum())}"
            row[f"{g} margin"] = _med(cols[f"{g}_margin"][m])
        out.append(row)
    return out


def guarantee_sections(cols: dict) -> list[str]:
    """'Guarantees kept' tables: by model, then by model and each swept parameter."""
    if "theorem_applies" not in cols or not np.isfinite(cols["theorem_applies"]).any():
        return []
    md = ["## Guarantees kept, by model\n",
          "Per guarantee: episodes where it held / episodes where the theorem applies and "
          "the verdict was decided; median signed margin (SI units; >= 0 inside the "
          "bound). MuJoCo rows carry the verdicts a row's scalars decide (capture by T2, "
          "max-range bound, safety margin). counterexamples: guarantees broken while "
          "every model hypothesis held, in the rows where that was measured (the ideal "
          "unicycle meets the theorem's model by construction).\n",
          markdown_table(guarantee_rows(cols, ["model", "role"]))]  # fmt: skip
    for key in [c for c in cols if c.startswith("p:") and c not in ("p:model", "p:seed")]:
        if _varies(cols, key):
            md.append(f"## Guarantees kept, by model and {key[2:]}\n")
            md.append(markdown_table(guarantee_rows(cols, ["model", key])))
    return md


def markdown_table(rows: list[dict]) -> str:
    if not rows:
        return "(no episodes)\n"
    heads = list(rows[0])
    lines = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r[h]) for h in heads) + " |")
    return "\n".join(lines) + "\n"


def _varies(cols, name) -> bool:
    if name not in cols:
        return False
    v = cols[name]
    if v.dtype == object:
        return len(set(v)) > 1
    v = v[np.isfinite(v)] if v.dtype.kind == "f" else v
    return len(np.unique(v)) > 1


def _line_plot(ax, cols, x, y, mask, by, agg, logx=False):
    labels = sorted({tuple(cols[b][i] for b in by) for i in np.flatnonzero(mask)}, key=str)
    for lab in labels:
        m = mask.copy()
        for b, v in zip(by, lab, strict=True):
            m &= cols[b] == v
        xs = np.unique(cols[x][m])
        ys = [agg(cols, m & (cols[x] == xv)) for xv in xs]
        ax.plot(xs, ys, "o-", label=" / ".join(str(v) for v in lab))
    if logx:
        ax.set_xscale("log")
    ax.grid(True, alpha=0.3)


def _rate(cols, m):
    ok = m & ~np.isin(cols["status"], FAILED)
    return float(cols["captured"][ok].mean()) if ok.any() else math.nan


def _time_or_ratio(cols, m):
    r = _med(cols["capture_time_ratio"][m])
    return r if math.isfinite(r) else _med(cols["capture_time"][m])


def _min_ratio(cols, m):
    return _med(cols["min_range_ratio"][m])


def _breach(cols, m):
    ok = m & ~np.isin(cols["status"], FAILED)
    return float(cols["safety_breached"][ok].mean()) if ok.any() else math.nan


def write_report(directory: str | Path, out: str | Path | None = None) -> Path:
    """Write report.md and the figures; returns the report folder."""
    plt = _plt()
    cols = read_results(directory)
    out = Path(out) if out is not None else Path(directory) / "report"
    out.mkdir(parents=True, exist_ok=True)
    n = len(cols["episode_id"])
    name = cols["sweep"][0] if n else Path(directory).name
    md = [f"# Sweep report: {name}\n", f"{n} episodes.\n"]
    pursuit = cols["role"] == "pursuit"
    evasion = cols["role"] == "evasion"
    statuses = {s: int((cols["status"] == s).sum()) for s in sorted(set(cols["status"]))}
    md.append("Status counts: " + ", ".join(f"{k} {v}" for k, v in statuses.items()) + "\n")
    md.append("## By model and law\n")
    md.append(markdown_table(summarize_groups(cols, ["role", "model", "law"])))
    has_t2 = bool(np.isfinite(cols["T2"]).any())
    figures = []

    if _varies(cols, "floor_friction"):
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        mask = pursuit if pursuit.any() else np.ones(n, dtype=bool)
        _line_plot(axes[0], cols, "floor_friction", None, mask, ["model", "law"], _rate, True)
        axes[0].set(xlabel="floor friction μ", ylabel="capture rate", ylim=(-0.05, 1.05))
        _line_plot(
            axes[1], cols, "floor_friction", None, mask, ["model", "law"], _time_or_ratio, True
        )
        axes[1].set(
            xlabel="floor friction μ",
            ylabel="median capture time / T2" if has_t2 else "median capture time (s)",
        )
        if has_t2:
            axes[1].axhline(1.0, color="k", lw=0.8, ls="--")
        axes[0].legend(fontsize=8)
        fig.suptitle(f"{name}: capture against floor friction")
        figures.append(_save(fig, out / "friction.png", plt))
        md.append("## Against floor friction\n")
        md.append(markdown_table(summarize_groups(cols, ["model", "law", "floor_friction"])))

    limit_keys = [k for k in ("wheel_speed_limit_rad_s", "torque_limit_nm") if _varies(cols, k)]
    if limit_keys and pursuit.any():
        fig, axes = plt.subplots(
            2, len(limit_keys), figsize=(5 * len(limit_keys), 7), squeeze=False
        )
        for j, key in enumerate(limit_keys):
            _line_plot(axes[0, j], cols, key, None, pursuit, ["saturation_policy"], _rate)
            axes[0, j].set(ylabel="capture rate", ylim=(-0.05, 1.05))
            _line_plot(axes[1, j], cols, key, None, pursuit, ["saturation_policy"], _time_or_ratio)
            axes[1, j].set(
                xlabel=key, ylabel="median T / T2" if has_t2 else "median capture time (s)"
            )
        axes[0, 0].legend(fontsize=8, title="saturation")
        fig.suptitle(f"{name}: pursuit against actuator limits")
        figures.append(_save(fig, out / "limits.png", plt))
        md.append("## Pursuit against actuator limits\n")
        md.append(
            markdown_table(summarize_groups(cols, ["saturation_policy", *limit_keys], pursuit))
        )
    if limit_keys and evasion.any():
        fig, axes = plt.subplots(
            2, len(limit_keys), figsize=(5 * len(limit_keys), 7), squeeze=False
        )
        for j, key in enumerate(limit_keys):
            _line_plot(axes[0, j], cols, key, None, evasion, ["saturation_policy"], _min_ratio)
            axes[0, j].axhline(1.0, color="k", lw=0.8, ls="--")
            axes[0, j].set(ylabel="median min range / ρ_min")
            _line_plot(axes[1, j], cols, key, None, evasion, ["saturation_policy"], _breach)
            axes[1, j].set(xlabel=key, ylabel="breach rate", ylim=(-0.05, 1.05))
        axes[0, 0].legend(fontsize=8, title="saturation")
        fig.suptitle(f"{name}: evasion safety margin against actuator limits")
        figures.append(_save(fig, out / "evasion_limits.png", plt))
        md.append("## Evasion against actuator limits\n")
        md.append(
            markdown_table(summarize_groups(cols, ["saturation_policy", *limit_keys], evasion))
        )

    if (
        len(np.unique(np.round(cols["delta0"], 6))) >= 6
        and len(np.unique(np.round(cols["gamma0"], 6))) >= 6
    ):
        panels = sorted({(cols["model"][i], cols["law"][i]) for i in range(n)})
        fig, axes = plt.subplots(
            1, len(panels), figsize=(4.2 * len(panels), 4.2), squeeze=False, sharey=True
        )
        tmax = np.nanmax(cols["capture_time"]) if np.isfinite(cols["capture_time"]).any() else 1
        sc = None
        for j, (mod, law) in enumerate(panels):
            ax = axes[0, j]
            m = (cols["model"] == mod) & (cols["law"] == law)
            cap = m & cols["captured"]
            miss = m & ~cols["captured"]
            sc = ax.scatter(
                cols["delta0"][cap], cols["gamma0"][cap], c=cols["capture_time"][cap],
                cmap="viridis", vmin=0, vmax=tmax, s=28, marker="s",
            )  # fmt: skip
            ax.scatter(cols["delta0"][miss], cols["gamma0"][miss], c="red", marker="x", s=28)
            rate = cols["captured"][m].mean() if m.any() else math.nan
            ax.set(title=f"{mod}, {law}: {100 * rate:.0f}% captured", xlabel="δ0 (rad)")
            ax.set_xlim(-math.pi - 0.2, math.pi + 0.2)
            ax.set_ylim(-math.pi - 0.2, math.pi + 0.2)
        axes[0, 0].set_ylabel("γ0 (rad)")
        if sc is not None:
            fig.colorbar(sc, ax=axes[0, -1], label="capture time (s)")
        fig.suptitle(f"{name}: globality over (δ0, γ0); red ×: not captured")
        figures.append(_save(fig, out / "globality.png", plt))
        md.append("## Globality over (δ0, γ0)\n")
        md.append(markdown_table(summarize_groups(cols, ["model", "law"])))

    if _varies(cols, "law") or _varies(cols, "opponent"):
        groups = summarize_groups(cols, ["law", "opponent", "model"], pursuit)
        if groups:
            fig, axes = plt.subplots(1, 2, figsize=(12, 5.5))
            labels = [f"{g['law']} / {g['opponent']} / {g['model']}" for g in groups]
            x = np.arange(len(groups))
            axes[0].bar(x, [g["capture rate"] for g in groups], color="C0")
            axes[0].set(ylabel="capture rate", ylim=(0, 1.05))
            axes[1].bar(x, [g["capture time (s)"] for g in groups], color="C1")
            axes[1].set(ylabel="median capture time (s)")
            for ax in axes:
                ax.set_xticks(x, labels, fontsize=7, rotation=90)
                ax.grid(True, axis="y", alpha=0.3)
            fig.suptitle(f"{name}: laws against opponents")
            figures.append(_save(fig, out / "laws.png", plt))
            md.append("## Laws against opponents\n")
            md.append(markdown_table(groups))

    covered = {
        f"p:{k}"
        for k in ("mujoco.floor_friction", "mujoco.wheel_speed_limit_rad_s",
                  "mujoco.torque_limit_nm", "ic.delta0", "ic.gamma0", "seed", "model",
                  "law.kind", "opponent.kind", "mujoco.saturation_policy")
    }  # fmt: skip
    for key in [c for c in cols if c.startswith("p:") and c not in covered]:
        v = cols[key]
        if v.dtype.kind != "f" or len(np.unique(v[np.isfinite(v)])) < 2:
            continue
        fig, ax = plt.subplots(figsize=(5.5, 4))
        name = key[2:]  # the swept key heads its column ("law.k"), never a stand-in
        cols_k = dict(cols, **{name: v})
        if pursuit.any():
            _line_plot(ax, cols_k, name, None, pursuit, ["model", "law"], _rate)
            ax.set(ylabel="capture rate", ylim=(-0.05, 1.05))
        else:
            _line_plot(ax, cols_k, name, None, evasion, ["model", "law"], _min_ratio)
            ax.set(ylabel="median min range / ρ_min")
        ax.set(xlabel=key[2:])
        ax.legend(fontsize=8)
        slug = key[2:].replace(".", "_")
        figures.append(_save(fig, out / f"axis_{slug}.png", plt))
        md.append(f"## Against {key[2:]}\n")
        md.append(markdown_table(summarize_groups(dict(cols_k), ["model", "law", name])))

    md.extend(guarantee_sections(cols))
    md.append("## Figures\n")
    md.extend(f"![{p.stem}]({p.name})\n" for p in figures)
    (out / "report.md").write_text("\n".join(md))
    return out


def _save(fig, path: Path, plt) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
