"""Cost of the instrumentation: rerun logging against the simulation, and video frames/s.

(a) Rerun: wall time of ``simulate_mujoco(scenario)`` alone against ``record_run`` of its
    trajectory, paired and interleaved (each repeat simulates, then records what it
    simulated; ``--repeats`` of them after one warm-up pair that pays the imports and
    rerun's start-up); prints the medians, the median and spread (min-max) of the per-pair
    ratio record / simulate, and whether it meets issue 22's target, <= 5 % on every paper
    case. The recording is given the run's guarantees block, computed outside the timer, as
    ``pe-mujoco run --rrd`` and reproduce give it the block their summary.json already holds.
(b) Video: frames/s of :func:`pe_mujoco.outputs.video.render_frames` at the chosen resolution
    (steady state, after the first frame), of a whole :func:`render_video` (scene build,
    rendering and H.264 encoding), and, with ``--quality``, of rendering with the model's
    shadows and 4x multisampling for comparison. Target: >= 60 frames/s at 640x480.

Usage::

    python experiments/overhead.py                 # pursuit-case1, 5 repeats, 640x480
    python experiments/overhead.py --all-cases --no-video  # rerun on the 4 paper cases
    python experiments/overhead.py --smoke         # a few seconds (the test runs this)
    python experiments/overhead.py --no-video --breakdown   # + rerun's per-file, per-chunk,
                                                            # blueprint and per-thread cost
    perf record python experiments/overhead.py --record-loop 300  # only recordings

Prints one ``key: value`` line per figure; ``--json FILE`` also writes them.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(REPO))

from pe_mujoco.spec.scenarios import PAPER_CASES  # noqa: E402

#: Issue 22's target: recording costs at most this fraction of the run it records.
RERUN_TARGET = 0.05


def load_baseline(checkout: Path) -> Any:
    """Another checkout's ``pe_mujoco/outputs/recording.py`` as a module (it imports the
    rest of pe_mujoco from this one), to time its ``record_run`` beside this one's."""
    import importlib.util

    path = Path(checkout) / "pe_mujoco" / "outputs" / "recording.py"
    spec = importlib.util.spec_from_file_location("baseline_recording", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _record_baseline(baseline: Any, scenario: Any, trajs: dict, path: Path, blocks: dict) -> None:
    """The baseline's record_run, given the guarantees blocks where it takes them (an older
    one judges the run itself, as it did)."""
    import inspect

    if "guarantees" in inspect.signature(baseline.record_run).parameters:
        baseline.record_run(scenario, trajs, path, guarantees=blocks)
    else:
        baseline.record_run(scenario, trajs, path)


def measure_rerun(
    case: str,
    repeats: int,
    t_final: float | None = None,
    baseline: Any = None,
    blueprint_part: bool = False,
) -> dict[str, float]:
    """Median wall times (s) of simulate_mujoco and of record_run, and their ratio (the
    median, min and max over the paired repeats). With ``baseline`` (:func:`load_baseline`)
    each repeat also records with it, the two in alternating order: its overhead and the
    median per-repeat ratio record / baseline record. With ``blueprint_part`` each repeat
    also records without the blueprint (``blueprint=False``), in the same alternation: the
    median per-repeat difference is what the blueprint costs; and writes the recording's
    parts built beforehand (:func:`~pe_mujoco.outputs.recording.write_parts`: the same name,
    blueprint and chunks), rerun's part alone, what record_run would cost if all of its own
    work were free (its ratio to the simulation is the floor of the overhead)."""
    from pe_mujoco.engines.mujoco.serial import simulate_mujoco
    from pe_mujoco.outputs.recording import record_run, recording_parts, write_parts
    from pe_mujoco.spec.scenarios import get_scenario
    from pe_mujoco.theory.guarantees import guarantees_block
    from pe_mujoco.theory.summary import theorem_bounds

    overrides: dict[str, Any] = {} if t_final is None else {"t_final": t_final}
    scenario = get_scenario(case, overrides)
    bounds = theorem_bounds(scenario)
    with tempfile.TemporaryDirectory() as tmp:
        rrd = Path(tmp) / "overhead.rrd"
        t0 = time.perf_counter()
        traj = simulate_mujoco(scenario)
        t1 = time.perf_counter()
        blocks = {"mujoco": guarantees_block(scenario, traj, bounds)}  # the run's summary has it
        t2 = time.perf_counter()
        record_run(scenario, {"mujoco": traj}, rrd, guarantees=blocks)  # warm-up
        t3 = time.perf_counter()
        if baseline is not None:
            _record_baseline(baseline, scenario, {"mujoco": traj}, rrd, blocks)
        sims: list[float] = []
        times: dict[str, list[float]] = {"new": [], "baseline": [], "no_blueprint": [],
                                         "rerun_only": []}  # fmt: skip
        cpu: dict[str, list[float]] = {"caller": [], "rerun": []}  # of the "new" records
        order = ["new"] + ["baseline"] * (baseline is not None)
        order += ["no_blueprint", "rerun_only"] * blueprint_part
        for i in range(repeats):
            a = time.perf_counter()
            traj = simulate_mujoco(scenario)
            b = time.perf_counter()
            blocks = {"mujoco": guarantees_block(scenario, traj, bounds)}
            if blueprint_part:  # the parts built outside the timer, the chunks made
                name_, batch, bp = recording_parts(scenario, {"mujoco": traj}, guarantees=blocks)
                prebuilt = (name_, _Made(batch.chunks()), bp)
            for name in order if i % 2 == 0 else order[::-1]:
                c, pc, tc = time.perf_counter(), time.process_time(), time.thread_time()
                if name == "rerun_only":
                    write_parts(rrd, prebuilt)
                elif name == "baseline":
                    _record_baseline(baseline, scenario, {"mujoco": traj}, rrd, blocks)
                else:
                    record_run(scenario, {"mujoco": traj}, rrd, guarantees=blocks,
                               blueprint=name == "new")  # fmt: skip
                times[name].append(time.perf_counter() - c)
                if name == "new":  # CPU of this thread, and of the others (rerun's)
                    cpu["caller"].append(time.thread_time() - tc)
                    cpu["rerun"].append(time.process_time() - pc - cpu["caller"][-1])
            sims.append(b - a)
        recs, bases = times["new"], times["baseline"]
        size = rrd.stat().st_size
    sim, rec = statistics.median(sims), statistics.median(recs)
    ratios = [r / s for r, s in zip(recs, sims, strict=True)]
    out = {
        "rerun_samples": float(len(traj.t)),
        "rerun_sim_s": sim,
        "rerun_record_s": rec,
        "rerun_overhead_ratio": statistics.median(ratios),
        "rerun_overhead_ratio_min": min(ratios),
        "rerun_overhead_ratio_max": max(ratios),
        "rerun_sim_plus_record_over_sim": (sim + rec) / sim,
        "rerun_first_sim_s": t1 - t0,
        "rerun_first_record_s": t3 - t2,
        "rerun_file_bytes": float(size),
        "rerun_record_caller_cpu_s": statistics.median(cpu["caller"]),
        "rerun_record_rerun_threads_cpu_s": statistics.median(cpu["rerun"]),
    }
    if times["no_blueprint"]:
        out["rerun_blueprint_s"] = statistics.median(
            [r - n for r, n in zip(recs, times["no_blueprint"], strict=True)]
        )
        out["rerun_only_s"] = statistics.median(times["rerun_only"])
        out["rerun_only_ratio"] = statistics.median(
            [r / s for r, s in zip(times["rerun_only"], sims, strict=True)]
        )
    if bases:
        base_ratios = [r / s for r, s in zip(bases, sims, strict=True)]
        out["rerun_baseline_record_s"] = statistics.median(bases)
        out["rerun_baseline_overhead_ratio"] = statistics.median(base_ratios)
        out["rerun_record_over_baseline"] = statistics.median(
            [r / b for r, b in zip(recs, bases, strict=True)]
        )
    return out


class _Made:
    """Chunks made beforehand, in the place of recording_parts' batch (its ``chunks()``)."""

    def __init__(self, chunks: list) -> None:
        self._chunks = chunks

    def chunks(self) -> list:
        return self._chunks


def measure_breakdown(repeats: int, n: int = 1767) -> dict[str, float]:
    """What rerun charges (s, medians of ``repeats``): an empty file (stream, file sink,
    name, footer, close); each small static chunk (one entity's SeriesLines style, from 40
    of them); each temporal chunk of ``n`` rows of 4 series (from 10 of them), the latter
    two as differences to one entity alone; and a file holding only record_run's
    blueprint of pursuit-case1's MuJoCo panels (its own stream, its 32 chunks, its
    manifest), as a difference to the empty file, in wall time and in CPU (all threads)."""
    import uuid

    import numpy as np
    import rerun as rr

    from pe_mujoco.outputs.recording import (
        APP_ID,
        PANELS,
        _Batch,
        _replayed_blueprint,
        _series_style,
    )
    from pe_mujoco.spec.scenarios import get_scenario

    scenario = get_scenario("pursuit-case1")
    panels = {p for p, _ in PANELS}

    t = np.linspace(0.0, 10.0, n)
    v = np.random.default_rng(0).random((n, 4))
    style = _series_style(("a", "b"), ((1, 2, 3), (4, 5, 6)), None)

    cpu: dict[str, list[float]] = {"empty": [], "blueprint": []}

    def one(path: Path, statics: int, temporals: int, blueprint: bool = False) -> float:
        a, c = time.perf_counter(), time.process_time()
        rec = rr.RecordingStream(APP_ID, recording_id=uuid.uuid4().hex)
        rec.save(path)
        rec.send_recording_name("breakdown")
        if blueprint:
            rec.send_blueprint(_replayed_blueprint(scenario, panels, 5.0))
        if statics or temporals:
            b = _Batch()
            for e in range(temporals):
                b.scalars(f"t{e}", t, v, list("abcd"), [(1, 2, 3)] * 4)
            for e in range(statics):
                b.static_components(f"s{e}", style)
            b.send(rec)
        rec.disconnect()
        if not (statics or temporals):
            cpu["blueprint" if blueprint else "empty"].append(time.process_time() - c)
        return time.perf_counter() - a

    shapes = {"empty": (0, 0), "one": (0, 1), "statics": (40, 1), "temporals": (0, 10),
              "blueprint": (0, 0, True)}  # fmt: skip
    times: dict[str, list[float]] = {k: [] for k in shapes}
    with tempfile.TemporaryDirectory() as tmp:
        for k, shape in shapes.items():  # warm-up
            one(Path(tmp) / f"{k}.rrd", *shape)
        cpu["empty"].clear()
        cpu["blueprint"].clear()
        for _ in range(repeats):
            for k, shape in shapes.items():
                times[k].append(one(Path(tmp) / f"{k}.rrd", *shape))
    med = {k: statistics.median(v) for k, v in times.items()}
    return {
        "breakdown_empty_file_s": med["empty"],
        "breakdown_empty_file_cpu_s": statistics.median(cpu["empty"]),
        "breakdown_blueprint_s": med["blueprint"] - med["empty"],
        "breakdown_blueprint_cpu_s": statistics.median(cpu["blueprint"])
        - statistics.median(cpu["empty"]),
        "breakdown_static_chunk_s": (med["statics"] - med["one"]) / 40,
        "breakdown_temporal_chunk_s": (med["temporals"] - med["one"]) / 9,
        "breakdown_temporal_rows": float(n),
    }


def record_loop(case: str, n: int) -> dict[str, float]:
    """Simulate ``case`` once, then only record it ``n`` times (given its guarantees block,
    as in :func:`measure_rerun`), for a profiler to see where a recording's time goes;
    prints and returns the mean wall time and the CPU of this thread and of the others
    (rerun's) per recording (s)."""
    from pe_mujoco.engines.mujoco.serial import simulate_mujoco
    from pe_mujoco.outputs.recording import record_run
    from pe_mujoco.spec.scenarios import get_scenario
    from pe_mujoco.theory.guarantees import guarantees_block
    from pe_mujoco.theory.summary import theorem_bounds

    scenario = get_scenario(case)
    traj = simulate_mujoco(scenario)
    blocks = {"mujoco": guarantees_block(scenario, traj, theorem_bounds(scenario))}
    with tempfile.TemporaryDirectory() as tmp:
        rrd = Path(tmp) / "loop.rrd"
        record_run(scenario, {"mujoco": traj}, rrd, guarantees=blocks)  # warm-up
        a, pc, tc = time.perf_counter(), time.process_time(), time.thread_time()
        for _ in range(n):
            record_run(scenario, {"mujoco": traj}, rrd, guarantees=blocks)
        wall, caller = time.perf_counter() - a, time.thread_time() - tc
        rerun = time.process_time() - pc - caller
    out = {"loop_record_s": wall / n, "loop_caller_cpu_s": caller / n,
           "loop_rerun_threads_cpu_s": rerun / n}  # fmt: skip
    print(f"{case}: {n} recordings, {out['loop_record_s'] * 1e3:.2f} ms each, CPU "
          f"{out['loop_caller_cpu_s'] * 1e3:.2f} ms on this thread and "
          f"{out['loop_rerun_threads_cpu_s'] * 1e3:.2f} ms on rerun's")  # fmt: skip
    return out


def measure_video(
    case: str, n_frames: int, width: int, height: int, camera: str, quality: bool
) -> dict[str, float]:
    """Frames/s of rendering (steady state), of a whole video, and optionally high quality."""
    import numpy as np

    from pe_mujoco.engines.mujoco.serial import simulate_mujoco
    from pe_mujoco.outputs.video import (
        HIGH_QUALITY,
        RenderSettings,
        frame_times,
        render_frames,
        render_video,
    )
    from pe_mujoco.spec.scenarios import get_scenario

    fps = 30.0
    t_final = max(n_frames / fps, 0.1)
    scenario = get_scenario(case, {"t_final": t_final})
    traj = simulate_mujoco(scenario)
    times = np.arange(n_frames) / fps

    def steady(settings: RenderSettings) -> float:
        it = render_frames(scenario, traj, times, width, height, camera, settings)
        next(it)  # scene build and GL context
        t0 = time.perf_counter()
        n = sum(1 for _ in it)
        return n / (time.perf_counter() - t0)

    out = {"video_width": float(width), "video_height": float(height)}
    out["video_render_fps"] = steady(RenderSettings())
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        path = render_video(scenario, traj, Path(tmp) / "overhead.mp4", fps, width, height, camera)
        dt = time.perf_counter() - t0
        n_video = len(frame_times(traj, fps))
        out["video_frames"] = float(n_video)
        out["video_end_to_end_fps"] = n_video / dt
        out["video_file_bytes"] = float(path.stat().st_size)
    if quality:
        out["video_render_fps_shadows_msaa4"] = steady(HIGH_QUALITY)
    return out


def run(argv: list[str] | None = None) -> dict[str, float]:
    """Parse ``argv``, measure, print the figures; returns them ({name: value})."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--case", default="pursuit-case1", help="scenario (default pursuit-case1)")
    p.add_argument("--all-cases", action="store_true", help="rerun figures for the 4 cases")
    p.add_argument("--repeats", type=int, default=5, help="timed runs for the median")
    p.add_argument("--frames", type=int, default=300, help="video frames to render")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--camera", default="top", help="top, chase or a model camera")
    p.add_argument("--quality", action="store_true", help="also time shadows + 4x MSAA")
    p.add_argument("--no-video", action="store_true", help="skip the video figures")
    p.add_argument("--smoke", action="store_true", help="tiny run (a few seconds)")
    p.add_argument("--json", type=Path, metavar="FILE", help="also write the figures as JSON")
    p.add_argument("--breakdown", action="store_true",
                   help="also time rerun's own parts: an empty file, a chunk")  # fmt: skip
    p.add_argument("--record-loop", type=int, metavar="N",
                   help="only record the case's run N times, nothing else timed (for a "
                        "profiler: perf record python experiments/overhead.py "
                        "--record-loop 300)")  # fmt: skip
    p.add_argument("--baseline", type=Path, metavar="CHECKOUT",
                   help="also time another checkout's record_run in the same pairs "
                        "(e.g. a worktree of main)")  # fmt: skip
    args = p.parse_args(argv)
    baseline = None
    if args.baseline is not None:
        if not (args.baseline / "pe_mujoco" / "outputs" / "recording.py").is_file():
            p.error(f"--baseline {str(args.baseline)!r}: allowed a checkout of pe-mujoco "
                    "(holding pe_mujoco/outputs/recording.py)")  # fmt: skip
        baseline = load_baseline(args.baseline)

    if args.record_loop is not None:
        if args.record_loop < 1:
            p.error(f"--record-loop {args.record_loop}: allowed an integer >= 1")
        return record_loop(args.case, args.record_loop)
    t_final = None
    if args.smoke:
        args.repeats, args.frames, t_final = 1, 15, 2.0
    results: dict[str, float] = {}
    cases = [args.case] if not args.all_cases else list(PAPER_CASES)
    worst = 0.0
    for case in cases:
        r = measure_rerun(case, args.repeats, t_final, baseline, args.breakdown)
        if case == cases[0]:
            results.update(r)
        else:
            results.update({f"{k}[{case}]": v for k, v in r.items()})
        worst = max(worst, r["rerun_overhead_ratio"])
        meets = "meets" if r["rerun_overhead_ratio"] <= RERUN_TARGET else "MISSES"
        print(f"rerun, {case}" + (" (smoke)" if args.smoke else "") + ": simulate "
              f"{r['rerun_sim_s'] * 1e3:.1f} ms, record {r['rerun_record_s'] * 1e3:.1f} ms "
              f"for {r['rerun_samples']:.0f} samples -> overhead "
              f"{100 * r['rerun_overhead_ratio']:.1f} % (median of {args.repeats} pairs; "
              f"{100 * r['rerun_overhead_ratio_min']:.1f}-"
              f"{100 * r['rerun_overhead_ratio_max']:.1f} %): {meets} the target "
              f"<= {100 * RERUN_TARGET:.0f} %")  # fmt: skip
        if "rerun_blueprint_s" in r:
            print(f"  of which the blueprint {r['rerun_blueprint_s'] * 1e3:.1f} ms (median of "
                  "the per-pair differences to a recording without it)")  # fmt: skip
            print(f"  CPU of a recording: {r['rerun_record_caller_cpu_s'] * 1e3:.1f} ms on the "
                  f"caller's thread, {r['rerun_record_rerun_threads_cpu_s'] * 1e3:.1f} ms on "
                  "rerun's (batchers, file writer: encoding, LZ4, manifest)")  # fmt: skip
            print(f"  rerun's part alone (the same parts built beforehand, written: stream, "
                  f"file sink, encoding, footer) {r['rerun_only_s'] * 1e3:.1f} ms -> "
                  f"{100 * r['rerun_only_ratio']:.1f} % of the simulation: the floor of the "
                  "overhead for this content")  # fmt: skip
        if "rerun_baseline_record_s" in r:
            print(f"  baseline {args.baseline}: record {r['rerun_baseline_record_s'] * 1e3:.1f} "
                  f"ms -> overhead {100 * r['rerun_baseline_overhead_ratio']:.1f} %; this "
                  f"checkout / baseline {r['rerun_record_over_baseline']:.2f} (median of the "
                  "pairs)")  # fmt: skip
    if args.breakdown:
        b = measure_breakdown(2 if args.smoke else max(args.repeats, 3) * 3)
        results.update(b)
        print(f"rerun's own parts: an empty file {b['breakdown_empty_file_s'] * 1e3:.2f} ms "
              f"({b['breakdown_empty_file_cpu_s'] * 1e3:.2f} ms CPU), "
              f"a small static chunk {b['breakdown_static_chunk_s'] * 1e3:.2f} ms, a chunk "
              f"of {b['breakdown_temporal_rows']:.0f} rows of 4 series "
              f"{b['breakdown_temporal_chunk_s'] * 1e3:.2f} ms, the blueprint alone "
              f"{b['breakdown_blueprint_s'] * 1e3:.2f} ms "
              f"({b['breakdown_blueprint_cpu_s'] * 1e3:.2f} ms CPU)")  # fmt: skip
    results["rerun_overhead_ratio_worst"] = worst
    results["rerun_target_met"] = float(worst <= RERUN_TARGET)
    met = "met" if worst <= RERUN_TARGET else "NOT met"
    print(f"rerun overhead, worst of {len(cases)} case(s): {100 * worst:.1f} % -> target "
          f"<= {100 * RERUN_TARGET:.0f} % {met}")  # fmt: skip
    if not args.no_video:
        results.update(
            measure_video(
                args.case, args.frames, args.width, args.height, args.camera, args.quality
            )  # fmt: skip
        )
        print(f"video {args.width}x{args.height} ({args.camera}): render "
              f"{results['video_render_fps']:.0f} frames/s, whole video with encoding "
              f"{results['video_end_to_end_fps']:.0f} frames/s (target >= 60)")  # fmt: skip
        if "video_render_fps_shadows_msaa4" in results:
            print(f"video with shadows + 4x MSAA: "
                  f"{results['video_render_fps_shadows_msaa4']:.0f} frames/s")  # fmt: skip
    for k, v in results.items():
        print(f"{k}: {v:.6g}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return results


def main(argv: list[str] | None = None) -> int:
    run(argv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
