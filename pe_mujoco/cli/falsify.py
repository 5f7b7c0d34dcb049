"""The ``falsify`` sub-command of ``pe-mujoco`` (registered by pe_mujoco.cli.main)."""

from __future__ import annotations

import argparse
import os

from pe_mujoco.spec.registry import ENGINES
from pe_mujoco.spec.scenarios import ScenarioError

HELP = """\
Search the opponent's admissible turn-rate inputs (|omega| <= omega_max by construction,
speed at its nominal value), and optionally initial conditions and physical options, for
the run that comes closest to breaking one guarantee of Theorem 2 (pursuit) or Theorem 3
(evasion). The objective is the guarantee's robustness (negative = broken):

  capture-time    1 - T/T2                     max-range       1 - max rho / bound
  range-majorant  min rho_bar(t) - rho(t) (m)  safety-lower    min rho(t) - rho_lower(t) (m)
  rho-min         min rho(t) - rho_min (m)

SPEC.toml names the base scenario, the property, the input (knots, knot_dt,
interpolation) and the search box; see experiments/studies/falsify_*.toml and the studies
README. Every evaluation goes to DIR/<model>/<optimizer>.csv; running the same command again
resumes an interrupted search. The worst case is written as DIR/<model>/worst.toml, which
'pe-mujoco run' replays to the same number, with its figure, rerun recording and video;
DIR/convergence.png compares the search with random sampling at the same budget, and
DIR/summary.json gives the worst value per model.
"""

EPILOG = """\
examples:
  pe-mujoco falsify experiments/studies/falsify_tightness.toml --out out/tight
  pe-mujoco falsify SPEC.toml --out out/f --model both --budget 300 --workers 2
  pe-mujoco falsify SPEC.toml --out out/f --seed 3 --no-video
  pe-mujoco run out/tight/kinematic/worst.toml --plot      # replay the worst case
"""


def cmd_falsify(args: argparse.Namespace) -> int:
    from pe_mujoco.spec.files import check_input_file
    from pe_mujoco.studies.falsify import falsify, load_spec

    check_input_file("falsify spec", args.spec, must_exist=False)

    models = None
    if args.model is not None:
        models = list(ENGINES) if args.model == "both" else [args.model]
    if args.budget is not None and args.budget <= 0:
        raise ScenarioError(f"--budget {args.budget}: allowed an integer > 0 (evaluations)")
    workers = args.workers or os.cpu_count() or 1
    if workers < 1:
        raise ScenarioError(f"--workers {args.workers}: allowed an integer >= 1")
    if args.seed is not None and args.seed < 0:
        raise ScenarioError(f"--seed {args.seed}: allowed an integer >= 0")
    spec = load_spec(args.spec, models=models, budget=args.budget, seed=args.seed,
                     optimizer=args.optimizer, population=args.population,
                     baseline=False if args.no_baseline else None)  # fmt: skip
    falsify(spec, args.out, workers=workers, backend=args.backend, address=args.address,
            video=not args.no_video, accept_provenance=args.accept_provenance)  # fmt: skip
    return 0


def register(sub) -> None:
    sp = sub.add_parser(
        "falsify",
        help="search for the admissible opponent that comes closest to breaking a guarantee",
        description=HELP,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sp.add_argument("spec", metavar="SPEC.toml", help="falsification specification")
    sp.add_argument("--out", required=True, metavar="DIR", help="output folder (resumable)")
    sp.add_argument(
        "--model",
        choices=("kinematic", "mujoco", "both"),
        default=None,
        help="model(s) to attack, one search each (default: the spec's models)",
    )
    sp.add_argument(
        "--budget",
        type=int,
        default=None,
        help="evaluations per model and search (default: the spec's budget)",
    )
    sp.add_argument(
        "--workers", type=int, default=None, help="parallel workers (default: all cores)"
    )
    sp.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local process pool or Ray tasks (default local)",
    )
    sp.add_argument("--address", default=None, help="Ray cluster address (--backend ray)")
    sp.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed of the optimiser and the episodes (default: the spec's)",
    )
    sp.add_argument(
        "--optimizer",
        choices=("cma", "nevergrad", "random"),
        default=None,
        help="search algorithm (default: the spec's, else cma)",
    )
    sp.add_argument(
        "--population",
        type=int,
        default=None,
        help="candidates per generation (default: the spec's, else 32)",
    )
    sp.add_argument(
        "--no-baseline",
        action="store_true",
        help="skip the random-sampling baseline at the same budget",
    )
    sp.add_argument("--no-video", action="store_true", help="skip the worst case's video")
    sp.add_argument(
        "--accept-provenance",
        action="store_true",
        help="continue a folder whose evaluations another pe-mujoco, MuJoCo, numpy or robot "
        "model made (each row records its provenance)",
    )
    sp.set_defaults(func=cmd_falsify)
