"""``pe-mujoco``: run the paper's pursuit and evasion laws on ideal unicycles and in MuJoCo.

Sub-commands: ``list``, ``show``, ``run``, ``replay``, ``reproduce``, ``view``, ``sweep``,
``report``, ``falsify``, ``bench``. Every error in the input (unknown scenario or key, a value
out of range, a malformed file) prints one line ``pe-mujoco: error: ...`` naming the field and
the allowed values, and exits with code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

from pe_mujoco.engines.mujoco.episode import lane
from pe_mujoco.spec.errors import UserError
from pe_mujoco.spec.files import check_input_file
from pe_mujoco.spec.registry import ENGINES
from pe_mujoco.spec.scenarios import (
    REPRODUCE_CASES,
    Scenario,
    get_scenario,
    list_scenarios,
    load_scenario_dict,
    parse_override,
)
from pe_mujoco.studies.runs import (  # noqa: F401 - the run service, re-exported
    long_run_line,
    run_model,
    run_to_dir,
)

MODELS = (*ENGINES, "both")


class CliError(UserError):
    """An input error of the command line itself (a flag's value)."""


def build_scenario(name: str, sets: list[str] | None, seed: int | None) -> Scenario:
    """The scenario ``name`` (built-in or a .toml file) with ``--set`` overrides; a folder,
    an unreadable file, a non-finite number or an ``stl`` that is not text is one line."""
    import math

    check_input_file("scenario", name, must_exist=False)
    overrides = dict(parse_override(s) for s in (sets or []))
    for key, value in overrides.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise CliError(f"--set {key}={value}: allowed a finite number")
        if key == "stl" and not (
            isinstance(value, str)
            or (isinstance(value, list) and all(isinstance(v, str) for v in value))
        ):
            raise CliError(
                f"--set stl={value!r}: allowed an STL formula as text, or a list of them"
            )
    if seed is not None:
        overrides["seed"] = seed
    return get_scenario(name, overrides)


# --- sub-commands ----------------------------------------------------------------------
def cmd_list(args: argparse.Namespace) -> int:
    for name in list_scenarios():
        data = load_scenario_dict(name)
        print(f"{name:16s} {data.get('role', ''):8s} {data.get('description', '')}")
    return 0


#: What each [law] key means and which law kind reads it (the file accepts them all).
LAW_KEYS = {
    "epsilon": ("global, half-global", "kinematic advantage (-): v >= (1 + eps) v_opponent"),
    "c0": ("global, half-global", "saturation gain in tanh(c0 delta) (1/rad)"),
    "c": ("global, half-global", "terminal gain of the c/rho turn-rate term (m/s)"),
    "k": ("global", "exponential gain (1/s)"),
    "eta": ("global", "(rad) null: the largest allowed by eq. (eta)"),
    "v_max": ("half-global", "speed cap (m/s)"),
    "omega_cap": ("half-global", "turn-rate cap (rad/s)"),
    "gain": ("pure-pursuit", "omega = gain * gamma (1/s)"),
    "speed": ("pure-pursuit", "constant speed (m/s); null: (1 + epsilon) v_opponent"),
}


def cmd_show(args: argparse.Namespace) -> int:
    import dataclasses

    from pe_mujoco.spec.config import capture_radius

    s = build_scenario(args.scenario, args.set, args.seed)
    data = s.to_dict()
    data["mujoco"] = dataclasses.asdict(s.mujoco)  # every option in effect, defaults included
    print(json.dumps(data, indent=2, default=str))
    kind = s.law.kind
    print(f"law keys (kind {kind!r} reads the marked ones):")
    for key, (kinds, meaning) in LAW_KEYS.items():
        used = "*" if kind in kinds.split(", ") else " "
        print(f"  {used} {key:10s} {kinds:20s} {meaning}")
    cfg = s.mujoco
    print(
        f"MuJoCo runs: capture radius max({s.capture_radius:g}, mujoco.min_capture_radius "
        f"{cfg.min_capture_radius:g}) = {capture_radius(s):g} m, control {cfg.control_rate_hz:g} "
        f"Hz, saturation {cfg.saturation_policy!r}, floor friction {cfg.floor_friction:g}, "
        f"pass_through {str(cfg.pass_through).lower()}"
    )
    print(f"initial (rho, delta, gamma) = {s.initial_errors}")
    report = s.conditions()
    if report is not None:
        print(report)
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    opts = _output_options(args)  # first: no output option may fail after the simulation
    with warnings.catch_warnings():
        # the run's own hypothesis line (below) says it, measured on the run
        warnings.filterwarnings("ignore", message="opponent's turn rate can reach")
        s = build_scenario(args.scenario, args.set, args.seed)
    return _run(args, s, args.model, opts)


def cmd_replay(args: argparse.Namespace) -> int:
    from pe_mujoco.studies.falsify.outputs import scenario_toml
    from pe_mujoco.studies.sweep.replay import find_episode

    opts = _output_options(args)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="opponent's turn rate can reach")
        task = find_episode(args.source, args.episode_id)
    s = task.scenario
    out = Path(args.out) if args.out else Path("out") / f"{s.name}-{task.episode_id}"
    _writable_folder("--out", out)
    (out / "scenario.toml").write_text(
        scenario_toml(s, f"episode {task.episode_id} of sweep {s.name!r}, model {task.model}")
    )
    print(f"{s.name}: episode {task.episode_id}, model {task.model}, seed {task.seed}")
    return _run(args, s, task.model, opts, out)


def _output_options(args: argparse.Namespace) -> dict:
    """The video options of ``run``/``replay``, every output option checked (the video's
    file, fps, size and camera, the recording's file): one line before any work."""
    width, height = _parse_size(args.size)
    if not args.fps > 0:
        raise CliError(f"--fps={args.fps}: allowed > 0 (frames per second)")
    if args.speed is not None and not args.speed > 0:
        raise CliError(f"--speed={args.speed}: allowed > 0 (1 = real time, 10 = 10x faster)")
    opts = {"fps": args.fps, "width": width, "height": height, "camera": args.camera,
            "speed": args.speed}  # fmt: skip
    if args.video is not None:
        from pe_mujoco.outputs.video import check_video_options

        check_video_options(args.video, **opts)
    if args.rrd is not None:
        from pe_mujoco.outputs.recording import check_recording_path

        check_recording_path(args.rrd)
    return opts


def _run(
    args: argparse.Namespace, s: Scenario, model: str, opts: dict, out: Path | None = None
) -> int:
    """``run``'s work for a resolved scenario (output options already checked)."""
    out = out or (Path(args.out) if args.out else Path("out") / s.name)
    for flag, path in (("--rrd", args.rrd), ("--video", args.video)):
        if path is not None:
            _writable_folder(flag, Path(path).parent)
    _writable_folder("--out", out)
    note = long_run_line(s, model, out, long=args.long)
    if note:
        print(f"pe-mujoco: {note}", file=sys.stderr)
    run_to_dir(s, model, out, plot=args.plot, rrd=args.rrd, video=args.video,
               video_options=opts)  # fmt: skip
    return 0


def _writable_folder(flag: str, folder: Path) -> None:
    """Create ``folder`` now, so that a bad output path fails before any computing."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise CliError(f"{flag}: cannot create the folder {str(folder)!r}: {e.strerror}") from None
    import os

    if not os.access(folder, os.W_OK):
        raise CliError(f"{flag}: the folder {str(folder)!r} is not writable")


def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise CliError(f"--size={text!r}: expected WIDTHxHEIGHT, e.g. 640x480") from None
    if w < 16 or h < 16 or w % 2 or h % 2:
        raise CliError(f"--size={text!r}: width and height must be even and >= 16 pixels")
    return w, h


def cmd_reproduce(args: argparse.Namespace) -> int:
    from pe_mujoco.studies.reproduce import reproduce

    if args.workers is not None and args.workers < 0:
        raise CliError(f"--workers {args.workers}: allowed an integer >= 0 (0: one per core)")
    _writable_folder("--out", Path(args.out))

    reproduce(
        Path(args.out),
        cases=args.cases or list(REPRODUCE_CASES),
        models=args.model,
        videos=not args.no_video,
        recordings=not args.no_rrd,
        seed=args.seed or 0,
        workers=args.workers or None,
    )
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    import shutil
    import subprocess

    path = Path(args.file)
    check_input_file("recording", path)
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    if _headless():
        raise CliError(
            f"no display here (DISPLAY and WAYLAND_DISPLAY unset): open {str(path)!r} in the web "
            f"viewer https://app.rerun.io (drag the file in), or inspect it here with "
            f"'rerun rrd print {path}' / 'rerun rrd stats {path}'"
        )
    return subprocess.call([exe, str(path)])


def _headless() -> bool:
    """No window can open: Linux (or BSD) with neither an X11 nor a Wayland display."""
    import os

    if not sys.platform.startswith(("linux", "freebsd", "openbsd")):
        return False
    return not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def cmd_bench(args: argparse.Namespace) -> int:
    import runpy

    script = Path(__file__).resolve().parents[2] / "experiments" / "bench.py"
    if not script.is_file():
        raise CliError(f"benchmark script {script} not found (run from a source checkout)")
    sys.argv = [str(script), *args.bench_args]
    runpy.run_path(str(script), run_name="__main__")
    return 0


def output_args(sp: argparse.ArgumentParser) -> None:
    """The output options of ``run`` and ``replay``: figure, recording, video, long runs."""
    sp.add_argument("--plot", action="store_true", help="write DIR/figure.png (paper layout)")
    sp.add_argument("--rrd", type=Path, metavar="FILE",
                    help="write a rerun recording (.rrd); a relative FILE is taken from the "
                    "working folder, like --out (not inside --out)")  # fmt: skip
    sp.add_argument(
        "--video",
        type=Path,
        metavar="FILE",
        help="render an .mp4 (of the MuJoCo run if any, else the kinematic one); a relative "
        "FILE is taken from the working folder, like --out (not inside --out)",
    )
    sp.add_argument("--fps", type=float, default=30.0, help="video frames per second (default 30)")
    sp.add_argument("--speed", type=float, default=None,
                    help="video playback speed-up: 1 real time, 10 ten times faster (default: "
                    "real time up to 20 s of video, else the smallest of 2, 5, 10, ... that "
                    "keeps it that short)")  # fmt: skip
    sp.add_argument(
        "--size", default="640x480", help="video WIDTHxHEIGHT in pixels (default 640x480)"
    )
    sp.add_argument("--camera", default="top",
                    help="video camera: top (tracking, top-down), chase (behind the pursuer), "
                    "or a model camera name (default top)")  # fmt: skip
    sp.add_argument("--long", action="store_true",
                    help="run a run of more than 1e7 samples (1e5 s at 100 Hz), which is "
                    "refused otherwise with what it costs (MuJoCo: estimated time and disk, "
                    "its logs stream to DIR and Ctrl-C keeps what was computed; kinematic: "
                    "the memory its trajectory needs)")  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="pe-mujoco",
        description=(
            "Global directional pursuit (Theorem 2) and evasion (Theorem 3) feedbacks of Wang & "
            "Krstic on ideal unicycles ('kinematic') and on MuJoCo differential-drive robots "
            "('mujoco'). All quantities in SI units: m, s, rad."
        ),
        epilog=(
            "examples:\n"
            "  pe-mujoco list\n"
            "  pe-mujoco run pursuit-case1 --model kinematic --out out/p1\n"
            "  pe-mujoco run pursuit-case2 --set capture_radius=0.05 --set law.k=0.5\n"
            "  pe-mujoco run my_scenario.toml --model both --plot\n"
            "  pe-mujoco reproduce --out report"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sp = sub.add_parser("list", help="list the built-in scenarios")
    sp.set_defaults(func=cmd_list)

    def scenario_args(sp: argparse.ArgumentParser) -> None:
        sp.add_argument(
            "scenario",
            help=f"built-in name ({', '.join(list_scenarios())}) or a scenario .toml file",
        )
        sp.add_argument(
            "--set",
            action="append",
            metavar="KEY=VALUE",
            help="override a scenario key with a dotted name, e.g. capture_radius=0.05, "
            "law.k=0.5, evader.theta=pi/4, mujoco.floor_friction=0.3 (repeatable)",
        )
        sp.add_argument("--seed", type=int, default=None, help="random seed (default: scenario's)")

    sp = sub.add_parser(
        "show", help="print a scenario, its initial errors and the theorem's conditions"
    )
    scenario_args(sp)
    sp.set_defaults(func=cmd_show)

    sp = sub.add_parser(
        "run",
        help="run one scenario, write summary.json and trajectory.npz",
        description="Run one scenario. Writes DIR/summary.json and DIR/trajectory.npz; with "
        "--model both, DIR/kinematic/, DIR/mujoco/ and DIR/comparison.json.",
    )
    scenario_args(sp)
    sp.add_argument("--model", choices=MODELS, default="kinematic",
                    help="ideal unicycles, MuJoCo robots, or both with a comparison "
                    "(default kinematic)")  # fmt: skip
    sp.add_argument("--out", metavar="DIR", help="output folder (default out/SCENARIO)")
    output_args(sp)
    sp.set_defaults(func=cmd_run)

    sp = sub.add_parser(
        "replay",
        help="run one row of a sweep's results table again, with its figure, recording, video",
        description="Resolve the episode EPISODE_ID of a sweep (its spec TOML, or its --out "
        "folder) and run it as the row was run: the same scenario, start, model and seed. "
        "Writes what `run` writes, plus DIR/scenario.toml (the row as a scenario file that "
        "`pe-mujoco run` takes).",
        epilog="example: pe-mujoco replay experiments/studies/slip.toml 3f2a9c01 --plot "
        "--video slip-row.mp4",
    )
    sp.add_argument("source", help="the sweep's spec TOML file or its --out folder")
    sp.add_argument("episode_id", help="the row's episode_id (or a prefix of >= 6 hex digits)")
    sp.add_argument("--out", metavar="DIR", help="output folder (default out/SWEEP-EPISODE_ID)")
    output_args(sp)
    sp.set_defaults(func=cmd_replay)

    sp = sub.add_parser(
        "reproduce",
        help="the paper's four cases, kinematic and MuJoCo, with figures and a summary table",
    )
    sp.add_argument("--out", default="report", metavar="DIR", help="report folder (default report)")
    sp.add_argument("--cases", nargs="*", choices=list(REPRODUCE_CASES), help="subset of the cases")
    sp.add_argument("--model", choices=MODELS, default="both", help="which models (default both)")
    sp.add_argument("--no-video", action="store_true", help="skip the videos")
    sp.add_argument("--no-rrd", action="store_true", help="skip the rerun recordings")
    sp.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    sp.add_argument(
        "--workers", type=int, default=None, help="processes side by side (default or 0: per core)"
    )
    sp.set_defaults(func=cmd_reproduce)

    sp = sub.add_parser("view", help="open a .rrd recording in the rerun viewer")
    sp.add_argument("file", help="the .rrd file")
    sp.set_defaults(func=cmd_view)

    try:  # sweep / report sub-commands (pe_mujoco.cli.sweep), when present
        from pe_mujoco.cli.sweep import register
    except ImportError:
        pass
    else:
        register(sub)

    from pe_mujoco.cli.falsify import register as register_falsify

    register_falsify(sub)

    sp = sub.add_parser(
        "bench",
        help="throughput of our episode loop against a bare mj_step loop (options go to "
        "experiments/bench.py: pe-mujoco bench --help)",
    )
    sp.add_argument(
        "bench_args", nargs=argparse.REMAINDER, help="arguments for experiments/bench.py"
    )
    sp.set_defaults(func=cmd_bench)
    return p


_WARNED: set[str] = set()


def _plain_warning_once(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings as one plain line ``warning: ...`` on stderr, each message once per process
    (no source line: a failed hypothesis is a fact about the run, not about our code)."""
    text = str(message)
    if text in _WARNED:
        return
    _WARNED.add(text)
    print(f"warning: {text}", file=sys.stderr)


def _terminate_as_interrupt() -> None:
    """SIGTERM (a scheduler's stop, ``kill``) ends a command as Ctrl-C does: what was computed
    is kept and the command says "interrupted" (exit 130)."""
    import signal
    import threading

    def handler(signum, frame):
        raise KeyboardInterrupt

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, handler)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["bench"]:  # everything after 'bench' is the benchmark script's own
        args = argparse.Namespace(command="bench", func=cmd_bench, bench_args=argv[1:])
    else:
        args = parser.parse_args(argv)
    _terminate_as_interrupt()
    try:
        lane.mode()  # a bad PE_MUJOCO_COMPILED is one error before any work
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*sufficient conditions violated.*")
            warnings.showwarning = _plain_warning_once
            return int(args.func(args) or 0)
    except UserError as e:  # anything else is a bug and shows its traceback
        print(f"pe-mujoco: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pe-mujoco: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
