"""Another revision's serial kernel against this checkout's, in one process, episode by episode.

What a change to the per-episode Python or the compiled loop is worth, measured where whole
bench runs cannot see it.

Whole runs of ``bench_ceiling.py`` taken one after the other move by +-2 % on this VM
(its speed changes within minutes), so a change worth 1 % of an episode is lost between
them. Here both kernels run in the same process on the same compiled scene: revision
REV's ``pe_mujoco/engines/mujoco/serial.py`` and ``.../episode/compiled.py`` (read with
``git show``, loaded as separate modules, REV's serial loop calling REV's compiled step;
every other module is this checkout's) and this checkout's, on bench_ceiling's episodes
(pursuit-case2 from seeded random starts), the two alternated episode by episode with the
order swapped each time. Every Trajectory series of each pair is checked equal, bit for bit
(the A/B compares speed, not results). Prints each kernel's median wall time per episode
(ms) and the median and mean of the per-episode differences (this checkout minus REV).

REV's ``serial.py`` must fit this checkout's other modules (plan, plausibility, tyre,
series): it is refused with the reason otherwise. A REV whose two files equal this
checkout's runs the same kernel twice: an A/A run, the harness's own noise (-0.016 ms an
episode of 18 ms at a quiet moment of this VM, -0.12 ms of 31 ms at a noisy one). REV's
compiled step is compiled once, into a temporary folder (~20 s). Both kernels take the
compiled lane from the first episode (PE_MUJOCO_COMPILED=1).

    python experiments/ab_serial.py --rev dad49f1 [--rounds 6] [--episodes 32] [--t-final 4]
    python experiments/ab_serial.py --smoke     # HEAD against the working tree, seconds
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "experiments"))  # bench_ceiling, as a script or under runpy
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

SERIAL = "pe_mujoco/engines/mujoco/serial.py"
COMPILED = "pe_mujoco/engines/mujoco/episode/compiled.py"
IMPORT = "from pe_mujoco.engines.mujoco.episode import compiled\n"


def _show(rev: str, path: str) -> str:
    out = subprocess.run(["git", "-C", str(REPO), "show", f"{rev}:{path}"], capture_output=True,
                         text=True, check=False)  # fmt: skip
    if out.returncode:
        raise SystemExit(f"ab_serial: --rev {rev!r}: git cannot show {path}: "
                         f"{out.stderr.strip()}")  # fmt: skip
    return out.stdout


def revision_episode(rev: str, folder: Path):
    """REV's Episode class (its serial.py calling its compiled.py), or this checkout's when
    REV's two files equal the working tree's."""
    serial, compiled = _show(rev, SERIAL), _show(rev, COMPILED)
    if serial == (REPO / SERIAL).read_text() and compiled == (REPO / COMPILED).read_text():
        from pe_mujoco.engines.mujoco.serial import Episode

        return Episode
    if IMPORT not in serial:
        raise SystemExit(f"ab_serial: --rev {rev}: its serial.py does not import the compiled "
                         "step as this harness expects ('" + IMPORT.strip() + "')")  # fmt: skip
    (folder / "ab_rev_compiled.py").write_text(compiled)
    (folder / "ab_rev_serial.py").write_text(serial.replace(IMPORT, "import ab_rev_compiled as "
                                                            "compiled\n"))  # fmt: skip
    sys.path.insert(0, str(folder))
    mods = {}
    for name in ("ab_rev_compiled", "ab_rev_serial"):
        spec = importlib.util.spec_from_file_location(name, folder / f"{name}.py")
        mods[name] = module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except Exception as e:  # an interface this checkout no longer has
            raise SystemExit(
                f"ab_serial: --rev {rev}: its {name[7:]}.py does not load "
                f"against this checkout: {type(e).__name__}: {e}"
            ) from e
    return mods["ab_rev_serial"].Episode


def _same(a, b) -> None:
    for key in ("t", "pursuer_pose", "evader_pose", "rho", "delta", "gamma", "cmd_pursuer"):
        if not np.array_equal(getattr(a, key), getattr(b, key)):
            raise SystemExit(f"ab_serial: the two kernels differ in {key}: not an A/B of speed")
    if a.extra.keys() != b.extra.keys():
        raise SystemExit(f"ab_serial: series {sorted(set(a.extra) ^ set(b.extra))} in one only")
    for key in a.extra:
        if not np.array_equal(a.extra[key], b.extra[key], equal_nan=True):
            raise SystemExit(f"ab_serial: the two kernels differ in {key}")


def run(argv: list[str] | None = None) -> dict[str, float]:
    import bench_ceiling as bc

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", default="HEAD", help="the revision to compare (default HEAD)")
    bc.add_episode_args(ap, rounds="--rounds", default=6)
    ap.add_argument("--smoke", action="store_true", help="HEAD, 4 episodes of 0.3 s, 1 round")
    args = ap.parse_args(argv)
    if args.smoke:
        args.rev, args.episodes, args.t_final, args.rounds = "HEAD", 4, 0.3, 1
    bc.check_episode_args(ap, args, rounds="--rounds")

    from pe_mujoco.engines.mujoco.episode.lane import ENV
    from pe_mujoco.engines.mujoco.serial import Episode

    # the compiled lane for both kernels from the first episode (else a process takes it
    # only after 80,000 samples: episode.lane)
    os.environ[ENV] = "1"

    with tempfile.TemporaryDirectory() as tmp:
        kernels = {"rev": revision_episode(args.rev, Path(tmp)), "this": Episode}
        c = bc.Ceiling(bc.scenarios(args.episodes, args.t_final, args.seed))
        for E in kernels.values():  # warm-up: compilation, caches
            for sc in c.scs[:3]:
                E(sc, c.cfg, physics=c.physics).run()
        ms: dict[str, list[float]] = {k: [] for k in kernels}
        for r in range(args.rounds):
            for i, sc in enumerate(c.scs):
                order = ("rev", "this") if (i + r) % 2 == 0 else ("this", "rev")
                out = {}
                for k in order:
                    t0 = time.perf_counter()
                    out[k] = kernels[k](sc, c.cfg, physics=c.physics).run()
                    ms[k].append(1e3 * (time.perf_counter() - t0))
                _same(out["rev"], out["this"])
    d = [b - a for a, b in zip(ms["rev"], ms["this"], strict=True)]
    res = {"rev_ms": statistics.median(ms["rev"]), "this_ms": statistics.median(ms["this"]),
           "diff_median_ms": statistics.median(d), "diff_mean_ms": statistics.mean(d)}  # fmt: skip
    print(f"serial kernel, {args.episodes} episodes x {args.rounds} rounds, alternated: "
          f"{args.rev} {res['rev_ms']:.3f} ms an episode, this checkout {res['this_ms']:.3f}; "
          f"this - {args.rev}: median {res['diff_median_ms']:+.4f} ms, mean "
          f"{res['diff_mean_ms']:+.4f} ms (every series equal, bit for bit)")  # fmt: skip
    return res


if __name__ == "__main__":
    run()
