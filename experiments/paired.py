"""The benchmarks' one statistic: throughput ratios to a baseline from paired, interleaved rounds.

A shared machine's load changes from second to second, so two loops timed one after the
other (or the best of N of each, taken at different moments) can differ by 30 % for the
same code. Here every round runs each variant once, back to back (the order rotated from
one round to the next, so no variant always runs first or last), and each variant's
throughput is divided by the baseline's **of the same round**; the figure reported is the
median of those per-round ratios, with their spread (min to max). Load that lasts a round
cancels out of its ratios; load that hits one variant of one round moves one ratio of N,
which the median ignores.

    from paired import paired_ratios, print_table
    stats = paired_ratios({"bare": f, "episode": g}, baseline="bare", repeats=7)

Each variant is a callable returning ``(work, seconds)``: the units of work it did
(physics steps) and the wall time (s) of the part to compare (setup excluded).

``parts=N`` interleaves finer: each variant is then called with a part index ``p`` (an
episode, say) and does part p only; a round runs part 0 of every variant (order rotated),
then part 1, and so on, and a variant's round is the sum of its parts. Load that changes
within a round then hits every variant alike (a round of whole runs lasts seconds here, and
this machine's speed moves by a third within that).
"""

from __future__ import annotations

import statistics
from collections.abc import Callable, Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class PairedStat:
    """One variant over the rounds: throughputs (work/s) and ratios to the baseline."""

    name: str
    throughputs: tuple[float, ...]
    ratios: tuple[float, ...]
    work: float

    @property
    def median_ratio(self) -> float:
        return statistics.median(self.ratios)

    @property
    def min_ratio(self) -> float:
        return min(self.ratios)

    @property
    def max_ratio(self) -> float:
        return max(self.ratios)

    @property
    def median_throughput(self) -> float:
        return statistics.median(self.throughputs)


def paired_ratios(
    variants: Mapping[str, Callable[[], tuple[float, float]]],
    baseline: str,
    repeats: int,
    warmup: bool = True,
    parts: int | None = None,
) -> dict[str, PairedStat]:
    """Run every variant once per round for ``repeats`` rounds, order rotated per round;
    returns each variant's :class:`PairedStat` (throughput per round and its ratio to the
    baseline's throughput in that round). ``warmup``: one untimed call of each first
    (imports, compiled models, caches). ``parts``: interleave by part (module docstring):
    each variant is called as ``variant(p)`` for p in range(parts)."""
    if baseline not in variants:
        raise ValueError(f"baseline {baseline!r} is not one of {list(variants)}")
    if repeats < 1:
        raise ValueError(f"repeats={repeats}: allowed an integer >= 1")
    if parts is not None and parts < 1:
        raise ValueError(f"parts={parts}: allowed an integer >= 1 or None")
    names = list(variants)
    pieces = [None] if parts is None else list(range(parts))

    def call(name: str, p: int | None) -> tuple[float, float]:
        return variants[name]() if p is None else variants[name](p)

    if warmup:
        for name in names:
            for p in pieces:
                call(name, p)
    rates: dict[str, list[float]] = {n: [] for n in names}
    work: dict[str, float] = {}
    for r in range(repeats):
        done = {n: [0.0, 0.0] for n in names}
        for i, p in enumerate(pieces):
            k = (r + i) % len(names)
            for name in names[k:] + names[:k]:
                w, s = call(name, p)
                done[name][0] += w
                done[name][1] += s
        for name, (w, s) in done.items():
            work[name] = w
            rates[name].append(w / s)
    base = rates[baseline]
    return {
        n: PairedStat(
            n, tuple(rates[n]), tuple(x / b for x, b in zip(rates[n], base, strict=True)), work[n]
        )
        for n in names
    }


def ratio_between(a: PairedStat, b: PairedStat) -> tuple[float, float, float]:
    """(median, min, max) over the rounds of a's throughput over b's in the same round."""
    r = [x / y for x, y in zip(a.throughputs, b.throughputs, strict=True)]
    return statistics.median(r), min(r), max(r)


def print_table(stats: Mapping[str, PairedStat], unit: str = "steps/s", notes=None) -> None:
    """Each variant's median throughput and its ratio to the baseline: median [min, max]."""
    first = next(iter(stats.values()))
    print(f"paired, interleaved rounds: {len(first.ratios)}; ratio = median [min, max] per round")
    width = max(len(n) for n in stats)
    for n, s in stats.items():
        extra = f"  {notes[n]}" if notes and n in notes else ""
        print(
            f"  {n:<{width}}  {s.median_throughput:12.0f} {unit}   ratio {s.median_ratio:6.3f} "
            f"[{s.min_ratio:.3f}, {s.max_ratio:.3f}]{extra}"
        )
