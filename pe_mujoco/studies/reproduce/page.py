"""``index.html`` of a ``reproduce`` report: one page with the tables, figures and videos.

:func:`report_html` renders the tables of :func:`pe_mujoco.studies.reproduce.report_tables` (the
same
as summary.md) and, per case, its figure (``<img>``), its video (``<video>``, H.264 MP4 plays
in every current browser) and links to the rerun recording, the per-model summary.json and
trajectory.npz, and comparison.json. Paths are relative to the report folder, so the folder
can be moved or served as is. No script, no external resource: the page is static HTML5
with a small inline stylesheet.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from pathlib import Path
from typing import Any

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 1.5em auto;
       max-width: 1250px; padding: 0 1em; color: #222; line-height: 1.4; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.6em; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.88em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.55em; text-align: left;
         vertical-align: top; }
th { background: #f1f3f5; }
td { font-variant-numeric: tabular-nums; }
p.note { font-size: 0.88em; color: #444; max-width: 70em; }
section.case { border-top: 2px solid #ddd; margin-top: 1.5em; }
figure { margin: 0.5em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
video { max-width: 100%; height: auto; background: #e9ecef; }
code { background: #f4f4f4; padding: 0 0.2em; }
"""


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _cell(text: Any) -> str:
    """A table cell: escaped, with **bold** spans (a COUNTEREXAMPLE) as <strong> in red."""
    parts = str(text).split("**")
    return "".join(
        f'<strong style="color:#c00">{_e(p)}</strong>' if i % 2 else _e(p)
        for i, p in enumerate(parts)
    )


def _code(text: str) -> str:
    """Escape ``text``, with `backticked` spans as <code>."""
    parts = str(text).split("`")
    return "".join(f"<code>{_e(p)}</code>" if i % 2 else _e(p) for i, p in enumerate(parts))


def _table(tab) -> list[str]:
    out = [f"<h2>{_e(tab.title)}</h2>"]
    if tab.intro:
        out.append(f'<p class="note">{_code(tab.intro)}</p>')
    out.append("<table>")
    out.append("<thead><tr>" + "".join(f"<th>{_e(h)}</th>" for h in tab.header) + "</tr></thead>")
    out.append("<tbody>")
    for row in tab.rows:
        out.append("<tr>" + "".join(f"<td>{_cell(c)}</td>" for c in row) + "</tr>")
    out.append("</tbody></table>")
    out += [f'<p class="note">{_code(n)}</p>' for n in tab.notes]
    return out


def _case_section(out: Path, r: dict[str, Any]) -> list[str]:
    case = r["case"]
    lines = [f'<section class="case" id="{_e(case)}">', f"<h2>{_e(case)}</h2>"]
    if r.get("figure"):
        lines.append(
            f'<figure><img src="{_e(r["figure"])}" alt="{_e(case)}: paths, range and angles '
            f'of each model, and their differences" loading="lazy">'
            f"<figcaption>{_e(case)}: figure.png</figcaption></figure>"
        )
    if r.get("video"):
        from pe_mujoco.outputs.video import poster_path

        poster = poster_path(r["video"])
        attr = f' poster="{_e(poster.as_posix())}"' if (out / poster).is_file() else ""
        lines.append(
            f'<video controls muted preload="metadata" width="640" height="480"{attr} '
            f'src="{_e(r["video"])}"><a href="{_e(r["video"])}">video</a></video>'
        )
    links = []
    for label, rel in (("rerun recording", r.get("recording")), ("video", r.get("video")),
                       ("figure", r.get("figure"))):  # fmt: skip
        if rel:
            links.append(f'<a href="{_e(rel)}">{_e(label)}</a>')
    for name in ("kinematic", "mujoco", "ideal"):
        for fname in ("summary.json", "trajectory.npz"):
            if (out / case / name / fname).is_file():
                links.append(f'<a href="{_e(f"{case}/{name}/{fname}")}">{name}/{fname}</a>')
    if (out / case / "comparison.json").is_file():
        links.append(f'<a href="{_e(f"{case}/comparison.json")}">comparison.json</a>')
    if links:
        lines.append("<p>Files: " + " · ".join(links) + "</p>")
    if r.get("notes"):
        lines.append(f'<p class="note">Note: {_e(r["notes"])}</p>')
    lines.append("</section>")
    return lines


def report_html(
    out: Path,
    rows: Sequence[dict[str, Any]],
    models: Sequence[str],
    seed: int,
    tables: Sequence[Any],
    intro: str,
) -> str:
    """The page's HTML text (write it to ``out/index.html``)."""
    title = "pe-mujoco: the paper's cases, ideal (kinematic) vs physical (MuJoCo)"
    body = [
        f"<h1>{_e(title)}</h1>",
        f"<p>Models: {_e(', '.join(models))}; seed {seed}. {_code(intro)}</p>",
        "<p>Cases: "
        + " · ".join(f'<a href="#{_e(r["case"])}">{_e(r["case"])}</a>' for r in rows)
        + '. Tables as text: <a href="summary.md">summary.md</a>, '
        '<a href="summary.csv">summary.csv</a>.</p>',
    ]
    for tab in tables:
        body += _table(tab)
    for r in rows:
        body += _case_section(out, r)
    body.append(
        '<p class="note">Open a recording with <code>pe-mujoco view CASE/recording.rrd</code> '
        "or <code>rerun CASE/recording.rrd</code>; without a display, open it in the web "
        'viewer at <a href="https://app.rerun.io">app.rerun.io</a> (drag the file in) or '
        "inspect it with <code>rerun rrd print CASE/recording.rrd</code>.</p>"
    )
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f"<title>{_e(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
        + "\n".join(body)
        + "\n</body>\n</html>\n"
    )
