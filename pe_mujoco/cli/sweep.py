"""``pe-mujoco sweep`` and ``pe-mujoco report``: registered by pe_mujoco.cli.main.

    pe-mujoco sweep SPEC.toml --out DIR [--backend local|ray] [--address ADDR]
                    [--workers N] [--smoke] [--limit N] [--retry-failed] [--no-progress]
                    [--extend] [--max-episodes N] [--accept-provenance]
    pe-mujoco report DIR [--out REPORT_DIR]

A sweep that ends with error rows in its table says how many and the first cause on its last
line and exits with code 3 (bad input: 2; interrupted, by SIGINT or SIGTERM: 130).

Optional packages (Ray, pyarrow, matplotlib) are imported inside the commands, so a missing
one never hides them.
"""

from __future__ import annotations

import argparse
import sys

#: Exit code of a sweep that ended with error rows in its table.
EXIT_ERRORS = 3


def cmd_sweep(args: argparse.Namespace) -> int:
    from pathlib import Path

    from pe_mujoco.spec.files import check_input_file
    from pe_mujoco.studies.sweep import load_spec, run_sweep

    check_input_file("sweep spec", args.spec, must_exist=False)
    spec = load_spec(args.spec, smoke=args.smoke)
    # a smoke run is a different spec: its own table, never mixed with the full one
    out = Path(args.out) / "smoke" if args.smoke else Path(args.out)
    rep = run_sweep(
        spec,
        out,
        backend=args.backend,
        workers=args.workers,
        address=args.address,
        progress=not args.no_progress,
        limit=args.limit,
        retry_failed=args.retry_failed,
        extend=args.extend,
        max_episodes=args.max_episodes,
        accept_provenance=args.accept_provenance,
    )
    share = rep.write_s / rep.wall_s if rep.wall_s > 0 else 0.0
    later = f", {rep.n_deferred} left for later (--limit)" if rep.n_deferred else ""
    dropped = f", {rep.n_dropped} torn or corrupt rows dropped and rerun" if rep.n_dropped else ""
    replaced = f", {rep.n_replaced} failed rows replaced" if rep.n_replaced else ""
    line = (
        f"{spec.name}: {rep.n_total} episodes, {rep.n_skipped} already done, {rep.n_run} run "
        f"in {rep.wall_s:.1f} s (writing {100 * share:.2f}%){later}{dropped}{replaced} -> "
        f"{rep.out / 'results.csv'}"
    )
    if rep.n_errors:
        cause = rep.first_error.splitlines()[0][:200] if rep.first_error else "no message"
        print(line, file=sys.stderr)
        print(
            f"pe-mujoco: error: {spec.name}: {rep.n_errors} episodes failed (status error; "
            f"first: {cause}): rerun with --retry-failed",
            file=sys.stderr,
        )
        return EXIT_ERRORS
    print(line, file=sys.stderr)
    return 0


def check_results_dir(text: str) -> None:
    """``report DIR``: a sweep's output folder that holds a results table (or the table
    itself), else one line saying what it is (a --smoke run's table is in ``DIR/smoke``)."""
    from pathlib import Path

    from pe_mujoco.spec.errors import UserError

    p = Path(text)
    if not p.exists():
        raise UserError(f"report {text!r} does not exist: allowed a sweep's --out folder")
    if p.is_file():
        if p.name != "results.csv":
            raise UserError(f"report {text!r} is a file: allowed a sweep's --out folder")
        return
    if not (p / "results.csv").is_file():
        hint = (
            f" (a --smoke run writes to {str(p / 'smoke')!r}: pe-mujoco report {p / 'smoke'})"
            if (p / "smoke" / "results.csv").is_file()
            else ": run 'pe-mujoco sweep SPEC --out DIR' first"
        )
        raise UserError(f"report {text!r} is a folder without a results table{hint}")


def cmd_report(args: argparse.Namespace) -> int:
    from pe_mujoco.studies.sweep.report import write_report

    check_results_dir(args.dir)
    if args.out is not None:
        from pe_mujoco.spec.files import writable_dir

        writable_dir(args.out)
    out = write_report(args.dir, args.out)
    print(f"report -> {out}", file=sys.stderr)
    return 0


def register(sub) -> None:
    """Add the ``sweep`` and ``report`` sub-commands to ``sub`` (argparse subparsers)."""
    sp = sub.add_parser("sweep", help="run a parameter sweep (TOML spec) into a results table")
    sp.add_argument("spec", metavar="SPEC", help="sweep specification (.toml)")
    sp.add_argument("--out", required=True, metavar="DIR", help="output folder (resumable)")
    sp.add_argument("--backend", choices=("local", "ray"), default="local")
    sp.add_argument("--address", default=None, help="Ray cluster address (--backend ray)")
    sp.add_argument("--workers", type=int, default=None, help="processes (default or 0: all cores)")
    sp.add_argument("--smoke", action="store_true", help="the spec's [smoke] size, into DIR/smoke")
    sp.add_argument(
        "--extend",
        action="store_true",
        help="add this spec's episodes to a folder that holds another spec's results",
    )
    sp.add_argument(
        "--max-episodes",
        type=int,
        default=100_000,
        metavar="N",
        help="refuse a spec with more episodes than N (default 100000)",
    )
    sp.add_argument(
        "--accept-provenance",
        action="store_true",
        help="continue a folder whose rows another pe-mujoco, MuJoCo, numpy or robot model "
        "made (each row records its provenance)",
    )
    sp.add_argument("--limit", type=int, default=None, help="run at most N new episodes")
    sp.add_argument("--retry-failed", action="store_true", help="rerun episodes that raised")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")
    sp.set_defaults(func=cmd_sweep)

    sp = sub.add_parser("report", help="tables and plots of a sweep's results")
    sp.add_argument("dir", metavar="DIR", help="a sweep's output folder")
    sp.add_argument("--out", default=None, help="report folder (default DIR/report)")
    sp.set_defaults(func=cmd_report)
