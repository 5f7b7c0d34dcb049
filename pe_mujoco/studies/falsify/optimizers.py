"""Ask/tell optimisers over the box [-1, 1]^D, each deterministic given its seed.

    cma        CMA-ES (the ``cma`` package, N. Hansen): x0 = 0, sigma0 = 0.5, box bounds
               through cma's BoundTransform, popsize = population. The centre x0 itself
               (zero turn rate: the opponent holds its heading; searched keys at the middle
               of their range) is injected as the first candidate: a search that never
               evaluates the obvious input can lose to it (study (a) did, without it).
    nevergrad  nevergrad's TwoPointsDE (differential evolution; population = the number of
               parallel workers), Array parametrization bounded to [-1, 1]. Not NGOpt: for
               some budgets its portfolio picks a scipy method run in a helper thread that
               keeps the interpreter from exiting.
    random     uniform samples in the box (the baseline every search is compared with),
               drawn RANDOM_BATCH at a time whatever the population: nothing is sequential
               in random sampling, and large batches are what the batch integrator is fast at.

``ask()`` returns one generation (population points); ``tell(xs, fs)`` takes their
robustness values (lower = closer to breaking). Determinism matters: an interrupted search
resumes by asking again from the same seed and telling the recorded values
(pe_mujoco.studies.falsify.search), which reproduces the uninterrupted run exactly.
"""

from __future__ import annotations

import numpy as np

from pe_mujoco.spec.scenarios import ScenarioError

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

    def __init__(self, dim: int, population: int, seed: int, centre: bool = True) -> None:
        import cma

        # cma draws from numpy's global RandomState (seeded by the 'seed' option); keep a
        # private copy of that state so nothing else in the process can shift the search.
        saved = np.random.get_state()  # noqa: NPY002 - cma's own generator
        opts = {"bounds": [-1.0, 1.0], "popsize": population, "seed": seed + 1,
                "verbose": -9, "CMA_stds": None}  # fmt: skip  # seed 0 would mean "random"
        self.es = cma.CMAEvolutionStrategy(np.zeros(max(dim, 2)), 0.5, opts)
        if centre:
            self.es.inject([np.zeros(max(dim, 2))], force=True)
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


class NevergradOpt:
    """nevergrad's TwoPointsDE with ``num_workers = population`` (one generation per ask)."""

    def __init__(self, dim: int, population: int, seed: int, budget: int) -> None:
        try:
            import nevergrad as ng
        except ImportError:
            raise ScenarioError(
                "optimizer='nevergrad' needs nevergrad: pip install nevergrad"
            ) from None
        param = ng.p.Array(shape=(dim,), lower=-1.0, upper=1.0)
        param.random_state = np.random.RandomState(seed)
        self.opt = ng.optimizers.TwoPointsDE(parametrization=param, budget=budget,
                                             num_workers=population)  # fmt: skip
        self.population = population
        self._cands: list = []

    def ask(self) -> list[np.ndarray]:
        self._cands = [self.opt.ask() for _ in range(self.population)]
        return [np.asarray(c.value, dtype=float) for c in self._cands]

    def tell(self, xs, fs) -> None:
        for c, f in zip(self._cands, fs, strict=True):
            self.opt.tell(c, float(f))


def make_optimizer(name: str, dim: int, population: int, seed: int, budget: int):
    """The optimiser ``name`` ('cma', 'nevergrad', 'random') over [-1, 1]^dim."""
    if name == "cma":
        return CMA(dim, population, seed)
    if name == "cma-nocentre":  # for the optimiser comparison only (bench_falsify --compare)
        return CMA(dim, population, seed, centre=False)
    if name == "nevergrad":
        return NevergradOpt(dim, population, seed, budget)
    if name == "random":
        return RandomSampler(dim, max(population, RANDOM_BATCH), seed)
    raise ScenarioError(f"optimizer={name!r}: allowed cma, nevergrad, random")
