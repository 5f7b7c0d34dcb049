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
) -> dict[str, PairedStat]:
    """Run every variant once per round for ``repeats`` rounds, order rotated per round;
    returns each variant's :class:`PairedStat` (throughput per round and its ratio to the
    baseline's throughput in that round). ``warmup``: one untimed call of each first
    (imports, compiled models, caches)."""
    if baseline not in variants:
        raise ValueError(f"baseline {baseline!r} is not one of {list(variants)}")
    if repeats < 1:
        raise ValueError(f"repeats={repeats}: allowed an integer >= 1")
    names = list(variants)
    if warmup:
        for name in names:
            variants[name]()
    rates: dict[str, list[float]] = {n: [] for n in names}
    work: dict[str, float] = {}
    for r in range(repeats):
        k = r % len(names)
        for name in names[k:] + names[:k]:
            w, s = variants[name]()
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
