"""The verdict table of both models for the reproduce page's cases and the example files.

    python experiments/verdict_table.py [--cases NAME_OR_TOML ...] [--out FILE.md]

Runs each case in the kinematic reference and in MuJoCo (MuJoCo's capture-radius floor for
both, as ``pe-mujoco run --model both`` does) and prints the markdown table of
:func:`pe_mujoco.theory.guarantees.verdict_markdown`: whether the theorem applies, each guarantee's
verdict (signed margin, first violation) and the causes measured in MuJoCo.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from pe_mujoco.spec.config import effective_scenario
from pe_mujoco.spec.scenarios import REPRODUCE_CASES, get_scenario
from pe_mujoco.studies.runs import run_model
from pe_mujoco.theory.guarantees import verdict_markdown

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = tuple(str(p) for p in sorted((ROOT / "experiments" / "examples").glob("*.toml")))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="*", default=[*REPRODUCE_CASES, *EXAMPLES])
    ap.add_argument("--out", type=Path, help="also write the table to this markdown file")
    ap.add_argument(
        "--smoke",
        action="store_true",
        help="one case, 1 s long (checks the script runs; not the table)",
    )
    args = ap.parse_args(argv)
    overrides = {"t_final": 1.0} if args.smoke else None
    if args.smoke:
        args.cases, args.out = args.cases[:1], None
    table = {}
    for case in args.cases:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the table says when a theorem does not apply
            s = effective_scenario(get_scenario(case, overrides))
        blocks = {}
        for model in ("kinematic", "mujoco"):
            _, summary = run_model(s, model, seed=s.seed)
            blocks[model] = summary["guarantees"]
        table[s.name] = blocks
        print(f"{s.name}: done", file=sys.stderr)
    text = "\n".join(verdict_markdown(table)) + "\n"
    print(text)
    if args.out:
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
