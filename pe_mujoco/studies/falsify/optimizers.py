"""Ask/tell optimisers over the box [-1, 1]^D, each deterministic given its seed.

CMA-ES evaluates the problem's *start points* first
(pe_mujoco.studies.falsify.spec.Problem.start_points: the centre, zero turn rate and every
searched key mid-range, then each searched key at either end of its range): a search that
never evaluates the obvious inputs can lose to them (study (a) did, without the centre; on
experiments/studies/falsify_known_worst_knots.toml CMA-ES from the centre alone never left
it in 2,000 evaluations, while the worst case sits on an edge).

    cma          CMA-ES (the ``cma`` package, N. Hansen): x0 = 0, sigma0 = 0.5, box bounds
                 through cma's BoundTransform, popsize = population, the start points
                 injected (the default: the optimiser comparison in
                 experiments/studies/README.md)
    cma-restart  CMA-ES with IPOP restarts (population doubled, from the best point) when
                 cma's stopping criteria fire
    nevergrad    nevergrad's TwoPointsDE (differential evolution; population = the number
                 of parallel workers), Array parametrization bounded to [-1, 1], its own
                 initial population (no start points). Not NGOpt: see NGOPT_NOTE.
    random       uniform samples in the box (the baseline every search is compared with),
                 drawn RANDOM_BATCH at a time whatever the population: nothing is sequential
                 in random sampling, and large batches are what the batch integrator is fast
                 at.

``ask()`` returns one generation (population points); ``tell(xs, fs)`` takes their
robustness values (lower = closer to breaking). Determinism matters: an interrupted search
resumes by asking again from the same seed and telling the recorded values
(pe_mujoco.studies.falsify.search), which reproduces the uninterrupted run exactly.
"""

from __future__ import annotations

import numpy as np

from pe_mujoco.spec.scenarios import ScenarioError

#: Why nevergrad's NGOpt portfolio is not offered (measured, experiments/studies/README.md).
NGOPT_NOTE = (
    "NGOpt (nevergrad 1.0.12; budget 2000, 32 workers, 3 dimensions) selects NGOpt16, whose "
    "metamodel step raised TypeError ('only 0-dimensional arrays can be converted to Python "
    "scalars') in its second generation (python experiments/bench_falsify.py --ngopt); for "
    "other budgets its portfolio picks a scipy method run in a helper thread that keeps the "
    "interpreter from exiting"
)

RANDOM_BATCH = 256


class RandomSampler:
    """Uniform samples in [-1, 1]^dim from ``np.random.default_rng(seed)``."""

    def __init__(self, dim: int, population: int, seed: int) -> None:
        self.dim, self.population = dim, population
        self.rng = np.random.default_rng(seed)

    def ask(self) -> list[np.ndarray]:
        return list(self.rng.uniform(-1.0, 1.0, (self.population, self.dim)))

    def tell(self, xs, fs) -> None:
        pass


class CMA:
    """CMA-ES from ``cma`` with its random draws kept off numpy's global generator."""

    def __init__(self, dim: int, population: int, seed: int, starts=None) -> None:
        import cma

        # cma draws from numpy's global RandomState (seeded by the 'seed' option); keep a
        # private copy of that state so nothing else in the process can shift the search.
        saved = np.random.get_state()  # noqa: NPY002 - cma's own generator
        opts = {"bounds": [-1.0, 1.0], "popsize": population, "seed": seed + 1,
                "verbose": -9, "CMA_stds": None}  # fmt: skip  # seed 0 would mean "random"
        self.es = cma.CMAEvolutionStrategy(np.zeros(max(dim, 2)), 0.5, opts)
        # cma injects genotypes: through the bound transform's inverse, so the candidate
        # asked is the start point itself (an edge at 1.0 injected as is comes back at 0.9875)
        inverse = self.es.boundary_handler.inverse
        self.es.inject([inverse(_pad(s, max(dim, 2))) for s in _starts(dim, starts)],
                       force=True)  # fmt: skip
        self.dim = dim
        self.state = np.random.get_state()  # noqa: NPY002 - cma's own generator
        np.random.set_state(saved)  # noqa: NPY002

    def ask(self) -> list[np.ndarray]:
        saved = np.random.get_state()  # noqa: NPY002 - cma's own generator
        np.random.set_state(self.state)  # noqa: NPY002
        try:
            xs = self.es.ask()
        finally:
            self.state = np.random.get_state()  # noqa: NPY002 - cma's own generator
            np.random.set_state(saved)  # noqa: NPY002
        self._padded = xs
        return [np.asarray(x[: self.dim], dtype=float) for x in xs]

    def tell(self, xs, fs) -> None:
        # cma finds its genotypes by the proposed points' values; a 1-D problem was padded
        # to 2-D (cma needs dim >= 2) with a dummy coordinate, restored here
        pts = [np.asarray(x) for x in xs] if self.dim >= 2 else self._padded
        self.es.tell(pts, list(fs))


def _starts(dim: int, starts) -> list[np.ndarray]:
    """The points evaluated first: ``starts`` (None: the centre alone)."""
    return [np.zeros(dim)] if starts is None else [np.asarray(s, dtype=float) for s in starts]


def _pad(x: np.ndarray, n: int) -> np.ndarray:
    out = np.zeros(n)
    out[: len(x)] = x
    return out


class CMARestarts(CMA):
    """CMA-ES with IPOP restarts (Auger and Hansen 2005): when cma's own stopping criteria
    fire (the step size collapsed, no progress: the search has converged), a new CMA-ES
    starts from the best point told so far with twice the population, sigma0 = 0.5 again
    and the next seed; bounds through cma's BoundTransform, as in :class:`CMA`."""

    def __init__(self, dim: int, population: int, seed: int, starts=None) -> None:
        super().__init__(dim, population, seed, starts)
        self.seed, self.population = seed, population
        self.restarts = 0
        self.best_x: np.ndarray | None = None
        self.best_f = np.inf

    def ask(self) -> list[np.ndarray]:
        if self.es.stop():
            import cma

            self.restarts += 1
            saved = np.random.get_state()  # noqa: NPY002 - cma's own generator
            np.random.set_state(self.state)  # noqa: NPY002
            opts = {"bounds": [-1.0, 1.0], "popsize": self.population * 2**self.restarts,
                    "seed": self.seed + 1 + self.restarts, "verbose": -9,
                    "CMA_stds": None}  # fmt: skip
            x0 = np.zeros(max(self.dim, 2))
            if self.best_x is not None:
                x0[: self.dim] = np.clip(self.best_x, -0.999, 0.999)
            self.es = cma.CMAEvolutionStrategy(x0, 0.5, opts)
            self.state = np.random.get_state()  # noqa: NPY002 - cma's own generator
            np.random.set_state(saved)  # noqa: NPY002
        return super().ask()

    def tell(self, xs, fs) -> None:
        i = int(np.argmin(fs))
        if fs[i] < self.best_f:
            self.best_f, self.best_x = float(fs[i]), np.asarray(xs[i], dtype=float)
        super().tell(xs, fs)


class NevergradOpt:
    """A nevergrad optimiser (``method``, e.g. TwoPointsDE) with ``num_workers =
    population`` (one generation per ask); ``starts`` are suggested first (the registry's
    ``nevergrad`` takes none: with the centre suggested, its search of the 5-D test
    quadratic ended 0.04 short of the optimum, tests/test_falsify.py)."""

    def __init__(self, dim: int, population: int, seed: int, budget: int,
                 method: str = "TwoPointsDE", starts=()) -> None:  # fmt: skip
        try:
            import nevergrad as ng
        except ImportError:
            raise ScenarioError(
                "optimizer='nevergrad' needs nevergrad: pip install nevergrad"
            ) from None
        param = ng.p.Array(shape=(dim,), lower=-1.0, upper=1.0)
        param.random_state = np.random.RandomState(seed)
        self.opt = ng.optimizers.registry[method](parametrization=param, budget=budget,
                                                  num_workers=population)  # fmt: skip
        for s in starts:
            self.opt.suggest(np.asarray(s, dtype=float))
        self.population = population
        self._cands: list = []

    def ask(self) -> list[np.ndarray]:
        self._cands = [self.opt.ask() for _ in range(self.population)]
        return [np.asarray(c.value, dtype=float) for c in self._cands]

    def tell(self, xs, fs) -> None:
        for c, f in zip(self._cands, fs, strict=True):
            self.opt.tell(c, float(f))


#: The optimisers by name: (dim, population, seed, budget, starts) -> an ask/tell optimiser.
#: ``starts``: the points evaluated first (None: the centre; random sampling takes none).
OPTIMIZERS = {
    "cma": lambda d, p, s, b, x0: CMA(d, p, s, x0),
    "cma-restart": lambda d, p, s, b, x0: CMARestarts(d, p, s, x0),
    "nevergrad": lambda d, p, s, b, x0: NevergradOpt(d, p, s, b, "TwoPointsDE"),
    "random": lambda d, p, s, b, x0: RandomSampler(d, max(p, RANDOM_BATCH), s),
}
#: For the optimiser comparison only (experiments/bench_falsify.py --compare).
COMPARE_ONLY = {
    "cma-nocentre": lambda d, p, s, b, x0: CMA(d, p, s, []),
    "cma-centre": lambda d, p, s, b, x0: CMA(d, p, s, None),
    "nevergrad-starts": lambda d, p, s, b, x0: NevergradOpt(
        d, p, s, b, "TwoPointsDE", _starts(d, x0)
    ),  # fmt: skip
}


def make_optimizer(name: str, dim: int, population: int, seed: int, budget: int,
                   starts=None):  # fmt: skip
    """The optimiser ``name`` (:data:`OPTIMIZERS`) over [-1, 1]^dim, evaluating ``starts``
    first (None: the centre)."""
    make = OPTIMIZERS.get(name) or COMPARE_ONLY.get(name)
    if make is None:
        raise ScenarioError(f"optimizer={name!r}: allowed {', '.join(OPTIMIZERS)}")
    return make(dim, population, seed, budget, starts)
