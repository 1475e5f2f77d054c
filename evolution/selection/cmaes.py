"""CMA-ES over the weights of a fixed network topology written in the descriptor genome.

The search space is a real vector ``x`` of ``n`` weights on a fixed topology:
every direct edge from the 16 sensor bits (inputs 0..15) and, with
``NetworkSpec.bias``, from the bias node 58 to the five outputs 53..57, so
``n = 17 x 5 = 85`` (80 without the bias). This is every edge a network without
hidden nodes can use: under the paper's 32 inputs the copy 16..31 folds onto
0..15 at decode time, so edges out of the copy would only duplicate these. The
network is then linear, ``action = argmax(W^T sensors + b)`` with the spec's
tie rule; the hidden nodes, the activation and ``weight_scale`` (argmax is scale
free) play no part.

``x`` is in units of the weight field: candidate ``x`` is written as a genome
whose descriptor ``i`` carries edge ``i`` with the 6-bit sign-magnitude weight
``clip(round(x_i), -31, 31)``; the remaining descriptors get weight 0 and are
inert under either mapping (``matrix[from][to] += 0``). Components beyond the
field's range are clipped in the genome, and the strategy ranks on
``score - BOUND_PENALTY * sum(excess**2)`` so that its mean stays within reach
of the box (argmax is scale free, so the mean could otherwise drift outward in
directions the fitness cannot see).

The strategy (:class:`Strategy`, shared with ``hybrid``) is Hansen's
full-covariance CMA-ES (``The CMA Evolution Strategy: A Tutorial``, as in
``purecma``): lambda = ``EvolveConfig.population`` candidates a generation,
weighted recombination of the best mu = lambda // 2, cumulative step-size
adaptation, rank-one and rank-mu covariance updates, the flat-fitness escape,
and here an eigendecomposition of C after every update. ``pursuit evolve
--method cmaes`` samples :data:`CMAES_POPULATION` candidates by default and
scales its default generations to the tournaments' episode budget
(:meth:`CMAES.default_generations`).
Start: mean 0 (all weights zero: a team that wanders at random), step size
:data:`SIGMA0`, C = I. The crossover and mutation operators are not used.

Everything runs vectorised over the R lockstep runs, and all of a run's state
(mean, sigma, C, its eigenvectors B and root eigenvalues D, the evolution paths
p_c and p_sigma, the update count and the generation's standard-normal draws) is
kept in ``GAState.extra`` with the runs on axis 0, so checkpoints restore it and
a run resumes bit-exactly. Each generation's draws come from a
``numpy.random.Generator`` seeded per run by one ``next_u64`` of the run's own
generator ``state.rng[r]``, so a run's numbers do not depend on the other runs.
The ``cma`` package is not used for the run itself: it keeps its state in a
Python object (checkpoints here are pickle-free arrays) and draws from numpy's
global generator (shared by all runs of a lockstep batch).

After :meth:`CMAES.tell` the population holds the genome of the new mean in
slot 0 (fitness NaN: it is never evaluated during the run) and the generation's
best ``lambda - 1`` candidates, best first, in slots 1.., so the final pick
(``Evolution.best_teams`` on held-out episodes) chooses between the mean and the
best recent samples.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from threadpoolctl import ThreadpoolController

from evolution import layout as K
from evolution.network import NetworkSpec
from evolution.selection.base import GAState, Selection, register
from pursuit_env import rng as PK

#: Sensor bits a robot has (``sensor_range`` 2): the inputs the topology reads.
N_SENSORS = 16
#: Largest magnitude of the 6-bit sign-magnitude weight field.
FIELD_MAX = (1 << (K.WEIGHT_BITS - 1)) - 1
#: Initial step size, in weight-field units (a quarter of the field's range).
SIGMA0 = 8.0
#: Rank penalty per squared field unit beyond +-FIELD_MAX.
BOUND_PENALTY = 1.0
#: Smallest population (lambda): below it mu = lambda // 2 leaves too little to recombine.
MIN_POPULATION = 4
#: Bounds on the step size, against under- and overflow only.
SIGMA_RANGE = (1e-8, 1e4)
#: Largest magnitude of any value of the search distribution a checkpoint may hold.
CMA_STATE_MAX = 1e12
_FILLER = (127, 127)  # from, to of an unused descriptor (weight 0)
# ``pursuit evolve --method cmaes`` evaluates every candidate each generation and
# needs many of them (20 settle early on a local optimum; 160 reached the targets on
# every seed: docs/study.md, section 4), so by default it samples 160 and keeps the
# default's episode budget: its generations and the curriculum's stages are scaled by
# 16 / population (a tournament, the unit the default's generations count, evaluates
# 16 genomes).
CMAES_POPULATION = 160
TOURNAMENT_EVALUATIONS = 16


# The strategy's linear algebra (85 x 85) runs on one BLAS thread: OpenBLAS's
# threads cost far more than they save at this size (an eigendecomposition took
# 80 times longer with two threads on a busy 2-core machine), and one thread
# makes the rounding independent of the machine's core count.
@functools.cache
def _blas() -> ThreadpoolController:
    return ThreadpoolController()


def _one_blas_thread():  # noqa: ANN202 - a context manager
    return _blas().limit(limits=1, user_api="blas")


def topology(spec: NetworkSpec) -> np.ndarray:
    """The searched edges, (n, 2) ``(source, output)`` node pairs, source-major.

    Sources are the sensor bits 0..15, then the bias node 58 when ``spec.bias``;
    each feeds the outputs 53..57 (EAT, left, right, up, down).
    """
    sources = list(range(N_SENSORS)) + ([K.BIAS] if spec.bias else [])
    return np.array([(s, o) for s in sources for o in range(K.OUTPUT0, K.BIAS)], np.int64)


def _fields(spec: NetworkSpec, src: int, dst: int) -> tuple[int, int]:
    """The ``from`` and ``to`` field values that name edge ``src -> dst`` under ``spec.mapping``."""
    if spec.mapping == "modulo":
        # from % 54: the slot 53 is the bias; to: 32 + to % 26.
        return (K.OUTPUT0 if src == K.BIAS else src), dst - K.HIDDEN0
    return src, dst


def _bits(value: int, width: int) -> list[int]:
    return [(value >> (width - 1 - i)) & 1 for i in range(width)]


def genome_template(spec: NetworkSpec) -> tuple[np.ndarray, np.ndarray]:
    """A genome holding the topology with all weights zero, and the weight bits' positions.

    Returns ``(template, weight_bits)``: (L,) uint8 and (n, 6) int64 indices of
    each edge's sign bit and 5 magnitude bits (big-endian) in the genome.
    """
    edges = topology(spec)
    if len(edges) > spec.n_descriptors:
        raise ValueError(f"cmaes writes {len(edges)} edges (the {N_SENSORS} sensor bits"
                         f"{' and the bias' if spec.bias else ''} to the 5 outputs): "
                         f"network.n_descriptors must be >= {len(edges)}, "
                         f"got {spec.n_descriptors}")
    fb, db = K.FIELD_BITS, K.DESCRIPTOR_BITS
    template = np.zeros(spec.genome_bits, np.uint8)
    for d in range(spec.n_descriptors):
        f, t = _fields(spec, *edges[d]) if d < len(edges) else _FILLER
        template[d * db : d * db + 2 * fb] = _bits(f, fb) + _bits(t, fb)
    weight_bits = np.arange(len(edges))[:, None] * db + 2 * fb + np.arange(K.WEIGHT_BITS)
    return template, weight_bits


def genomes_from_weights(x: np.ndarray, spec: NetworkSpec) -> np.ndarray:
    """Genomes (..., L) whose topology edges carry ``clip(round(x), -31, 31)``; ``x`` (..., n).

    Edge ``i`` of :func:`topology` decodes to weight ``q_i * spec.weight_scale``;
    every other descriptor has weight 0.
    """
    return write_weights(np.asarray(x, np.float64), *genome_template(spec))


def write_weights(x: np.ndarray, template: np.ndarray, weight_bits: np.ndarray) -> np.ndarray:
    """Genomes (..., L): ``template`` with weight field ``i`` (bits ``weight_bits[i]``,
    sign first) set to ``clip(round(x[..., i]), -31, 31)``.

    ``template`` is (L,) or broadcasts against ``x``'s leading axes (one genome
    per run: (R, 1, L) for ``x`` (R, k, n)).
    """
    if x.shape[-1] != len(weight_bits):
        raise ValueError(f"x has {x.shape[-1]} weights, the topology has {len(weight_bits)}")
    q = np.clip(np.rint(x), -FIELD_MAX, FIELD_MAX).astype(np.int64)
    out = np.broadcast_to(template, (*x.shape[:-1], template.shape[-1])).copy()
    shifts = np.arange(K.WEIGHT_BITS - 2, -1, -1)
    field = np.concatenate([(q < 0)[..., None], (np.abs(q)[..., None] >> shifts) & 1], axis=-1)
    out[..., weight_bits] = field.astype(np.uint8)
    return out


class Params:
    """The strategy's constants for dimension ``n`` and population ``lam`` (Hansen's defaults)."""

    def __init__(self, n: int, lam: int) -> None:
        self.n, self.lam, self.mu = n, lam, lam // 2
        w = np.log(self.mu + 0.5) - np.log(np.arange(1, self.mu + 1))
        self.weights = w / w.sum()
        self.mueff = 1.0 / float(np.sum(self.weights**2))
        mueff = self.mueff
        self.cc = (4 + mueff / n) / (n + 4 + 2 * mueff / n)
        self.cs = (mueff + 2) / (n + mueff + 5)
        self.c1 = 2 / ((n + 1.3) ** 2 + mueff)
        self.cmu = min(1 - self.c1, 2 * (mueff - 2 + 1 / mueff) / ((n + 2) ** 2 + mueff))
        self.damps = 1 + 2 * max(0.0, math.sqrt((mueff - 1) / (n + 1)) - 1) + self.cs
        self.chi_n = math.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n * n))
        # The candidate whose score, if equal to the best's, means a flat fitness.
        self.flat_rank = min(lam - 1, int(math.ceil(0.7 * lam)) - 1)

    @property
    def lazy_gap(self) -> int:
        """Updates between eigendecompositions by ``purecma``'s lazy rule,
        ``0.5 / ((c1 + cmu) n)`` (at least 1): C changes too little in fewer
        updates for a fresh B and D to matter."""
        return max(1, int(0.5 / ((self.c1 + self.cmu) * self.n)))


class Strategy:
    """Hansen's CMA-ES for R lockstep runs, its whole state in a dict of arrays.

    The state lives in ``extra`` (a ``GAState.extra``) under ``prefix`` + ``mean``,
    ``sigma``, ``C``, ``B``, ``D``, ``pc``, ``ps``, ``updates`` and ``z`` (the
    last generation's standard-normal draws), the runs on axis 0, so a
    checkpoint of ``extra`` resumes bit-exactly. The methods that search real
    weights (``cmaes``, ``hybrid``) share this one implementation.

    Args:
        n: dimension (weights searched).
        lam: candidates per generation (lambda).
        prefix: key prefix of the state in ``extra``.
        eigen_every: updates between eigendecompositions of C (1: after every
            update; ``purecma``'s lazy rule is :attr:`Params.lazy_gap`).
        bound_penalty: rank penalty per squared field unit beyond +-FIELD_MAX.
    """

    def __init__(self, n: int, lam: int, prefix: str = "cma_", eigen_every: int = 1,
                 bound_penalty: float = BOUND_PENALTY) -> None:
        self.n, self.lam, self.prefix = n, lam, prefix
        self.params = Params(n, lam)
        self.eigen_every = max(1, int(eigen_every))
        self.bound_penalty = float(bound_penalty)

    def key(self, name: str) -> str:
        """The ``extra`` key of state entry ``name``."""
        return self.prefix + name

    def schema(self, n_runs: int) -> dict:
        """The state's arrays (name -> ``pursuit_common.schema.Array``): every value finite
        and bounded (a checkpoint with NaN or 1e300 in it is refused)."""
        from pursuit_common.schema import Array

        n, lam, big, k = self.n, self.lam, CMA_STATE_MAX, self.key
        return {k("mean"): Array("float64", (n_runs, n), low=-big, high=big),
                k("sigma"): Array("float64", (n_runs,), low=SIGMA_RANGE[0], high=SIGMA_RANGE[1]),
                k("C"): Array("float64", (n_runs, n, n), low=-big, high=big),
                k("B"): Array("float64", (n_runs, n, n), low=-1.0 - 1e-6, high=1.0 + 1e-6),
                k("D"): Array("float64", (n_runs, n), low=0.0, high=big),
                k("pc"): Array("float64", (n_runs, n), low=-big, high=big),
                k("ps"): Array("float64", (n_runs, n), low=-big, high=big),
                k("updates"): Array("int64", (n_runs,), low=0, high=2**62),
                k("z"): Array("float64", (n_runs, lam, n), low=-big, high=big)}

    def init(self, extra: dict, mean: np.ndarray, sigma: float | np.ndarray) -> None:
        """A fresh distribution per run: ``mean`` (R, n), step size ``sigma``, C = I."""
        mean = np.array(mean, np.float64)
        n_runs, n, k = mean.shape[0], self.n, self.key
        eye = np.broadcast_to(np.eye(n), (n_runs, n, n))
        extra.update({k("mean"): mean,
                      k("sigma"): np.broadcast_to(np.asarray(sigma, np.float64),
                                                  (n_runs,)).copy(),
                      k("C"): eye.copy(), k("B"): eye.copy(), k("D"): np.ones((n_runs, n)),
                      k("pc"): np.zeros((n_runs, n)), k("ps"): np.zeros((n_runs, n)),
                      k("updates"): np.zeros(n_runs, np.int64),
                      k("z"): np.zeros((n_runs, self.lam, n))})

    def draw(self, extra: dict, rng: np.ndarray) -> np.ndarray:
        """The generation's candidates ``x`` (R, lambda, n); their draws go to ``extra``.

        Run ``r`` draws from a ``numpy.random.Generator`` seeded by one ``next_u64``
        of its own generator ``rng[r]``, so its numbers do not depend on the other runs.
        """
        n_runs = extra[self.key("mean")].shape[0]
        z = np.empty((n_runs, self.lam, self.n))
        for r in range(n_runs):
            seed = int(PK.next_u64(rng, r))
            z[r] = np.random.default_rng(seed).standard_normal((self.lam, self.n))
        extra[self.key("z")] = z
        with _one_blas_thread():
            return self.candidates(extra, z)[1]

    def candidates(self, extra: dict, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``y = B D z`` and ``x = mean + sigma y`` of draws ``z`` (R, k, n)."""
        k = self.key
        bd = extra[k("B")] * extra[k("D")][:, None, :]
        y = z @ np.swapaxes(bd, 1, 2)
        return y, extra[k("mean")][:, None, :] + extra[k("sigma")][:, None, None] * y

    def update(self, extra: dict, score: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The CMA-ES update of every run from the last draws' ``score`` (R, lambda), in
        ``extra``; returns the new mean (R, n) and the candidates' ranking (R, lambda).

        Candidates rank on ``score - bound_penalty * sum(excess**2)`` (the part of
        each component beyond +-FIELD_MAX), NaN last.
        """
        with _one_blas_thread():
            return self._update(extra, score)

    def _update(self, extra: dict, score: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p, e, k = self.params, extra, self.key
        z = e[k("z")]
        _, x = self.candidates(e, z)
        excess = np.maximum(np.abs(x) - FIELD_MAX, 0.0)
        value = score - self.bound_penalty * np.sum(excess * excess, axis=2)
        value = np.where(np.isnan(value), -np.inf, value)
        order = np.argsort(-value, axis=1, kind="stable")
        ranked = np.take_along_axis(value, order, axis=1)

        z_sel = np.take_along_axis(z, order[:, : p.mu, None], axis=1)
        b, d = e[k("B")], e[k("D")]
        y_sel = z_sel @ np.swapaxes(b * d[:, None, :], 1, 2)
        zw = p.weights @ z_sel  # (R, n)
        yw = p.weights @ y_sel
        sigma = e[k("sigma")]
        mean = e[k("mean")] + sigma[:, None] * yw
        # p_sigma uses C^(-1/2) y_w = B z_w.
        ps = (1 - p.cs) * e[k("ps")] + math.sqrt(p.cs * (2 - p.cs) * p.mueff) * (
            b @ zw[:, :, None])[:, :, 0]
        updates = e[k("updates")] + 1
        ps_norm = np.linalg.norm(ps, axis=1)
        hsig = ps_norm / np.sqrt(1 - (1 - p.cs) ** (2 * updates)) / p.chi_n < 1.4 + 2 / (p.n + 1)
        pc = (1 - p.cc) * e[k("pc")] + (hsig * math.sqrt(p.cc * (2 - p.cc) * p.mueff))[:, None] * yw
        rank_mu = np.swapaxes(y_sel * p.weights[None, :, None], 1, 2) @ y_sel
        keep = 1 - p.c1 - p.cmu + (~hsig) * p.c1 * p.cc * (2 - p.cc)
        c = (keep[:, None, None] * e[k("C")] + p.c1 * pc[:, :, None] * pc[:, None, :]
             + p.cmu * rank_mu)
        c = (c + np.swapaxes(c, 1, 2)) / 2
        sigma = sigma * np.exp((p.cs / p.damps) * (ps_norm / p.chi_n - 1))
        # Flat fitness (e.g. every candidate quantised to one genome): widen the search.
        flat = ranked[:, 0] == ranked[:, p.flat_rank]
        sigma = np.where(flat, sigma * math.exp(0.2 + p.cs / p.damps), sigma)
        sigma = np.clip(sigma, *SIGMA_RANGE)
        e.update({k("mean"): mean, k("sigma"): sigma, k("C"): c, k("pc"): pc, k("ps"): ps,
                  k("updates"): updates})
        due = updates % self.eigen_every == 0  # B and D are otherwise kept
        if due.any():
            eig, vec = np.linalg.eigh(c[due])
            b, d = e[k("B")].copy(), e[k("D")].copy()
            b[due], d[due] = vec, np.sqrt(np.maximum(eig, 1e-20))
            e.update({k("B"): b, k("D"): d})
        return mean, order


@register("cmaes")
class CMAES(Selection):
    """Full-covariance CMA-ES over the weights of :func:`topology`; lambda = population."""

    needs_class_evaluation = True  # one candidate drives the whole team
    cli_defaults = {"population": CMAES_POPULATION}
    ignores_operators = "it samples its candidates from its own search distribution"

    @classmethod
    def default_generations(cls, generations: int, population: int) -> int:
        """``generations`` tournaments' worth of evaluations: x 16 / population."""
        return max(1, round(generations * TOURNAMENT_EVALUATIONS / population))

    def __init__(self, population: int, operators, network=None) -> None:  # noqa: ANN001
        if isinstance(population, bool) or not isinstance(population, int | np.integer) \
                or population < MIN_POPULATION:
            raise ValueError(f"population must be >= {MIN_POPULATION} for cmaes (the candidates "
                             f"sampled per generation), got {population!r}")
        super().__init__(population, operators, network)
        self.template, self.weight_bits = genome_template(self.network)
        self.n = len(self.weight_bits)
        self.strategy = Strategy(self.n, population)
        self.params = self.strategy.params

    # -- state -----------------------------------------------------------------
    def state_schema(self, n_runs: int) -> dict:
        """The search distribution of every run (:class:`Strategy`'s state, keys ``cma_*``)."""
        return self.strategy.schema(n_runs)

    def finite_fitness_slots(self, generation: int) -> slice | None:
        """After a generation, slots 1.. hold the best candidates with their fitness."""
        return slice(1, None) if generation > 0 else None

    def init_state(self, state: GAState) -> None:
        """Put a fresh search distribution for every run into ``state.extra``."""
        self.strategy.init(state.extra, np.zeros((state.population.shape[0], self.n)), SIGMA0)

    def _candidates(self, state: GAState, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``y = B D z`` and ``x = mean + sigma y`` of draws ``z`` (R, k, n)."""
        return self.strategy.candidates(state.extra, z)

    # -- ask / tell --------------------------------------------------------------
    def ask(self, state: GAState) -> np.ndarray:
        """Sample lambda candidates per run into the population; all P slots, (R, P)."""
        if "cma_mean" not in state.extra:
            self.init_state(state)
        n_runs = state.population.shape[0]
        x = self.strategy.draw(state.extra, state.rng)
        state.population[:] = write_weights(x, self.template, self.weight_bits)
        state.fitness[:] = np.nan
        return np.broadcast_to(np.arange(self.population), (n_runs, self.population)).copy()

    def tell(self, state: GAState, asked: np.ndarray, fitness: np.ndarray) -> None:
        """Update every run's distribution from the candidates' ``fitness``; in place.

        Then slot 0 holds the new mean's genome and slots 1.. the best
        candidates, best first, with their fitness.
        """
        n_runs = asked.shape[0]
        score = np.empty((n_runs, self.population))
        np.put_along_axis(score, asked, fitness, axis=1)
        mean, order = self.strategy.update(state.extra, score)
        best = order[:, : self.population - 1]
        rows = np.arange(n_runs)[:, None]
        state.population[:, 1:] = state.population[rows, best]
        state.population[:, 0] = write_weights(mean, self.template, self.weight_bits)
        state.fitness[:, 1:] = score[rows, best]
        state.fitness[:, 0] = np.nan
        state.generation += 1
