"""Hypothesis strategies: random Markov chains, initial laws, timing policies and pull
patterns *sampled from the model* (so every pattern has positive probability).

Every chain is drawn as a matrix of non-negative weights (small integers, or
``eps * integer`` for the near-deterministic kind) and normalised by rows, so a failing
example prints exactly and shrinks towards the simplest matrix of its kind. The kind is
guaranteed by construction, not by filtering:

* ``ergodic``: a Hamiltonian cycle (drawn permutation) and one self-loop are forced
  positive, so the chain is irreducible and aperiodic whatever the other weights;
* ``periodic``: states get cyclic-class labels ``0..d-1`` (every class non-empty, ``d >= 2``)
  and each state moves to *every* state of the next class with a positive weight, so the
  chain is irreducible with period exactly ``d``;
* ``reducible``: two closed ergodic blocks and optionally one transient state that
  reaches everything;
* ``near_deterministic``: one dominant transition per row (weight 1) and the others
  ``eps * w`` with ``eps`` down to ``1e-6`` (ergodic variant: as above, with the cycle and
  the self-loop carried by the small weights if need be);
* ``with_zeros``: arbitrary weights in ``0..9`` with at least one positive per row
  (reducible, periodic, with transient states... anything).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from hypothesis import assume
from hypothesis import strategies as st

from goeformal.chains import MarkovSource
from goeformal.eavesdropping import EveModel
from goeformal.scheduling import SchedulingProblem, TimingPolicy

__all__ = [
    "Chain",
    "EveCase",
    "SchedulingCase",
    "any_chains",
    "distributions",
    "ergodic_chains",
    "eve_cases",
    "iid_chains",
    "near_deterministic_chains",
    "periodic_chains",
    "pulls_of_path",
    "reducible_chains",
    "scheduling_cases",
    "stationary_of",
    "timing_policies",
    "with_zeros_chains",
]

EPSILONS = (1e-2, 1e-3, 1e-4, 1e-6)


# --------------------------------------------------------------------------- chains


@dataclass(frozen=True)
class Chain:
    """A drawn chain: ``P = W / W.sum(axis=1)``. ``labels`` are the cyclic classes of a
    periodic chain, ``blocks`` the closed classes of a reducible one."""

    kind: str
    W: tuple[tuple[float, ...], ...]
    labels: tuple[int, ...] | None = None
    blocks: tuple[tuple[int, ...], ...] | None = None
    P: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        W = np.asarray(self.W, dtype=float)
        object.__setattr__(self, "P", W / W.sum(axis=1, keepdims=True))

    @property
    def n(self) -> int:
        return len(self.W)

    @property
    def period(self) -> int:
        return 1 if self.labels is None else max(self.labels) + 1


def _square(n: int, elements: st.SearchStrategy) -> st.SearchStrategy:
    return st.lists(
        st.lists(elements, min_size=n, max_size=n), min_size=n, max_size=n
    )


def _freeze(W: np.ndarray) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(int(x) if float(x).is_integer() else float(x) for x in row) for row in W)


def _force_cycle_and_loop(draw, W: np.ndarray, positive: st.SearchStrategy) -> None:
    """Make ``W`` irreducible and aperiodic: a drawn Hamiltonian cycle plus a self-loop,
    with weights drawn from ``positive``."""
    n = W.shape[0]
    perm = draw(st.permutations(range(n)))
    for i in range(n):
        a, b = perm[i], perm[(i + 1) % n]
        W[a, b] = max(W[a, b], draw(positive))
    W[perm[0], perm[0]] = max(W[perm[0], perm[0]], draw(positive))


@st.composite
def ergodic_chains(draw, n_min: int = 2, n_max: int = 4) -> Chain:
    n = draw(st.integers(n_min, n_max))
    W = np.array(draw(_square(n, st.integers(0, 9))), dtype=float)
    _force_cycle_and_loop(draw, W, st.integers(1, 9))
    return Chain("ergodic", _freeze(W))


@st.composite
def periodic_chains(draw, n_max: int = 5, d_max: int | None = None) -> Chain:
    n = draw(st.integers(2, n_max))
    d = draw(st.integers(2, min(n, d_max or n)))
    labels = list(range(d)) + draw(st.lists(st.integers(0, d - 1), min_size=n - d, max_size=n - d))
    perm = draw(st.permutations(range(n)))
    labels = [labels[perm[i]] for i in range(n)]
    W = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            if labels[j] == (labels[i] + 1) % d:
                W[i, j] = draw(st.integers(1, 9))
    return Chain("periodic", _freeze(W), labels=tuple(labels))


@st.composite
def reducible_chains(draw, n_max: int = 5) -> Chain:
    transient = draw(st.booleans())
    n_blocks_total = draw(st.integers(2, n_max - int(transient)))
    size_a = draw(st.integers(1, n_blocks_total - 1))
    n = n_blocks_total + int(transient)
    perm = draw(st.permutations(range(n)))
    a = sorted(perm[:size_a])
    b = sorted(perm[size_a:n_blocks_total])
    W = np.zeros((n, n))
    for block in (a, b):
        k = len(block)
        sub = np.array(draw(_square(k, st.integers(0, 9))), dtype=float)
        _force_cycle_and_loop(draw, sub, st.integers(1, 9))
        W[np.ix_(block, block)] = sub
    if transient:
        t = perm[n - 1]
        W[t] = draw(st.lists(st.integers(1, 9), min_size=n, max_size=n))
    return Chain("reducible", _freeze(W), blocks=(tuple(a), tuple(b)))


@st.composite
def near_deterministic_chains(draw, n_min: int = 2, n_max: int = 4, ergodic: bool = False) -> Chain:
    n = draw(st.integers(n_min, n_max))
    eps = draw(st.sampled_from(EPSILONS))
    W = np.array(draw(_square(n, st.integers(0, 9))), dtype=float) * eps
    if ergodic:
        _force_cycle_and_loop(draw, W, st.sampled_from([eps, 1.0]))
    targets = draw(st.lists(st.integers(0, n - 1), min_size=n, max_size=n))
    for i, j in enumerate(targets):
        W[i, j] = 1.0
    return Chain("near_deterministic" + ("_ergodic" if ergodic else ""), _freeze(W))


@st.composite
def with_zeros_chains(draw, n_min: int = 2, n_max: int = 4) -> Chain:
    n = draw(st.integers(n_min, n_max))
    W = np.array(draw(_square(n, st.integers(0, 9))), dtype=float)
    for i in range(n):
        if W[i].sum() == 0:
            W[i, draw(st.integers(0, n - 1))] = draw(st.integers(1, 9))
    return Chain("with_zeros", _freeze(W))


@st.composite
def iid_chains(draw, n_min: int = 2, n_max: int = 4) -> Chain:
    """An i.i.d. source: every row of ``P`` is the same law (zeros allowed)."""
    n = draw(st.integers(n_min, n_max))
    row = draw(st.lists(st.integers(0, 9), min_size=n, max_size=n).filter(lambda r: sum(r) > 0))
    return Chain("iid", _freeze(np.array([row] * n, dtype=float)))


def any_chains(n_max: int = 4) -> st.SearchStrategy[Chain]:
    """Every kind (the smoother must be exact on any chain)."""
    return st.one_of(
        ergodic_chains(n_max=n_max),
        with_zeros_chains(n_max=n_max),
        periodic_chains(n_max=n_max),
        reducible_chains(n_max=max(n_max, 3)),
        near_deterministic_chains(n_max=n_max),
    )


# --------------------------------------------------------------------------- laws


@st.composite
def distributions(draw, n: int, support: tuple[int, ...] | None = None) -> np.ndarray:
    """A law on ``0..n-1`` from integer weights (point masses included), supported in
    ``support`` if given."""
    idx = list(range(n)) if support is None else list(support)
    w = np.zeros(n)
    w[idx] = draw(st.lists(st.integers(0, 9), min_size=len(idx), max_size=len(idx)))
    if w.sum() == 0:
        w[draw(st.sampled_from(idx))] = 1
    return w / w.sum()


def _stationary_block(P: np.ndarray, block: list[int]) -> np.ndarray:
    Q = P[np.ix_(block, block)]
    k = len(block)
    A = np.vstack([Q.T - np.eye(k), np.ones((1, k))])
    b = np.zeros(k + 1)
    b[-1] = 1.0
    pi = np.linalg.lstsq(A, b, rcond=None)[0]
    return np.clip(pi, 0, None) / np.clip(pi, 0, None).sum()


def stationary_of(chain: Chain, weights: tuple[float, ...] | None = None) -> np.ndarray:
    """A stationary law of ``chain`` computed here (least squares on each closed block;
    for a reducible chain the mixture of the block laws with ``weights``)."""
    P, n = chain.P, chain.n
    if chain.blocks is None:
        return _stationary_block(P, list(range(n)))
    w = (0.5, 0.5) if weights is None else weights
    mu = np.zeros(n)
    for wk, block in zip(w, chain.blocks, strict=True):
        mu[list(block)] += wk * _stationary_block(P, list(block))
    return mu / mu.sum()


@st.composite
def timing_policies(draw, n: int, t_max: int | None = None) -> TimingPolicy:
    T = draw(st.integers(1, 4)) if t_max is None else t_max
    return TimingPolicy(np.array(draw(st.lists(st.integers(1, T), min_size=n, max_size=n))), T)


# --------------------------------------------------------------------------- Eve cases


def pulls_of_path(path: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Bob's pulls on a state path (written here from the definition: pull at step 0,
    then ``σ(s)`` steps after each received ``s``)."""
    y = np.zeros(len(path), dtype=bool)
    t = 0
    while t < len(path):
        y[t] = True
        t += int(sigma[path[t]])
    return y


@dataclass(frozen=True)
class EveCase:
    chain: Chain
    mu0: tuple[float, ...]
    sigma: tuple[int, ...]
    t_max: int
    path: tuple[int, ...]

    @property
    def source(self) -> MarkovSource:
        return MarkovSource(self.chain.P, np.asarray(self.mu0))

    @property
    def policy(self) -> TimingPolicy:
        return TimingPolicy(np.asarray(self.sigma), self.t_max)

    @property
    def model(self) -> EveModel:
        return EveModel(self.source, self.policy)

    @property
    def pulls(self) -> np.ndarray:
        return pulls_of_path(np.asarray(self.path), np.asarray(self.sigma))

    @property
    def n(self) -> int:
        return len(self.path) - 1


def _has_entropy(chain: Chain, mu0: np.ndarray) -> bool:
    try:
        return MarkovSource(chain.P, mu0).stationary_entropy > 1e-9
    except ValueError:
        return False


@st.composite
def eve_cases(
    draw,
    chains: st.SearchStrategy[Chain] | None = None,
    *,
    n_max: int = 7,
    n_min: int = 0,
    paths_limit: int = 3000,
    mu0: str = "any",
    policy: str = "any",
    t_max_max: int = 4,
    sigma_min: int = 1,
) -> EveCase:
    """A chain, ``μ0`` (``"any"`` or ``"stationary"``), a timing policy (``"any"``, or
    ``"periodic"``) and a state path of positive probability of length ``n + 1``, with
    ``n_min <= n`` and ``|S|^(n+1) <= paths_limit`` (so the brute-force oracle stays
    cheap; the cap wins over ``n_min``). The stationary
    law of the chain from ``μ0`` is not a point mass (the leakage is defined). ``σ`` takes
    values in ``sigma_min..t_max`` (``sigma_min = 2``: Bob never pulls twice in a row)."""
    chain = draw(chains if chains is not None else any_chains())
    n_states = chain.n
    if mu0 == "stationary":
        w = None
        if chain.blocks is not None:
            a = draw(st.integers(1, 9))
            b = draw(st.integers(0 if a else 1, 9))
            w = (a / (a + b), b / (a + b))
        law = stationary_of(chain, w)
    else:
        law = draw(distributions(n_states))
    # The leakage is undefined when the long-run law is a point mass (e.g. an absorbing
    # state reached from every start): such draws are rejected.
    assume(_has_entropy(chain, law))
    T = draw(st.integers(max(1, sigma_min), t_max_max))
    if policy == "periodic":
        sigma = (draw(st.integers(sigma_min, T)),) * n_states
    else:
        sigma = tuple(
            draw(st.lists(st.integers(sigma_min, T), min_size=n_states, max_size=n_states))
        )
    n_cap = max(0, int(math.log(paths_limit) // math.log(n_states)) - 1)
    n = draw(st.integers(min(n_min, n_max, n_cap), min(n_max, n_cap)))
    P = chain.P
    path = [draw(st.sampled_from(np.flatnonzero(law > 0).tolist()))]
    for _ in range(n):
        path.append(draw(st.sampled_from(np.flatnonzero(P[path[-1]] > 0).tolist())))
    return EveCase(chain, tuple(float(x) for x in law), sigma, T, tuple(path))


# --------------------------------------------------------------------------- Bob


@dataclass(frozen=True)
class SchedulingCase:
    chain: Chain
    mu0: tuple[float, ...]
    beta: float
    gamma: float
    t_max: int

    @property
    def problem(self) -> SchedulingProblem:
        src = MarkovSource(self.chain.P, np.asarray(self.mu0))
        return SchedulingProblem(src, beta=self.beta, gamma=self.gamma, t_max=self.t_max)


GAMMAS = (0.0, 0.3, 0.5, 0.8, 0.9, 0.95, 0.99)


@st.composite
def scheduling_cases(
    draw,
    chains: st.SearchStrategy[Chain] | None = None,
    *,
    gammas: tuple[float, ...] = GAMMAS,
    t_max_max: int = 4,
    policies_limit: int = 256,
) -> SchedulingCase:
    """Bob's problem: a chain, ``μ0``, ``β in {0, 0.1, ..., 2}``, ``γ`` from ``gammas``,
    ``t_max`` with ``t_max^|S| <= policies_limit`` (exhaustive search stays cheap)."""
    chain = draw(chains if chains is not None else st.one_of(ergodic_chains(), with_zeros_chains()))
    mu0 = draw(distributions(chain.n))
    cap = max(1, min(t_max_max, int(np.floor(policies_limit ** (1 / chain.n) + 1e-9))))
    return SchedulingCase(
        chain,
        tuple(float(x) for x in mu0),
        draw(st.integers(0, 20)) / 10,
        draw(st.sampled_from(gammas)),
        draw(st.integers(1, cap)),
    )
