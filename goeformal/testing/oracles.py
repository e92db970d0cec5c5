"""Reference computations written from the definitions, sharing no code path with
goeformal: the oracles that :mod:`goeformal.testing` (and the project's own ``checks/``)
compare goeformal against.

Each is the definition of Sec. II–III of the paper and ``docs/model.md`` computed the
plainest way, on tiny instances only:

* :func:`exact_posteriors`: ``Pr(s(m) | y(0..n))`` by depth-first enumeration of the state
  paths consistent with the pulls; :func:`path_leakage`, ``L_E(n; D)`` from it;
* :func:`path_leakage_distribution`: the exact law of ``L_E(n; D)`` (and Eve's accuracy
  ``η_E``) for *any* history-dependent Bob, by enumerating every state path;
* :func:`blind_laws`: ``μ0 P^m``;
* :func:`fannes_audenaert`: the sharp continuity bound of the entropy;
* :func:`cesaro_law`: the long-run (Cesàro) law of a finite chain from a start, and
  :func:`long_run_entropy`, ``H(μ)`` of it (the leakage's normaliser);
* :func:`per_step_posteriors`: forward–backward on the per-step HMM ``z = (s, c)`` built
  here from ``P`` and ``σ`` (``proofs/per_step_hmm.md``);
* :func:`per_step_chain`, :func:`cesaro_average`, :func:`discounted_from_start`,
  :func:`bellman_residual`: Bob's MDP as a plain Markov reward chain over ``(s, Δ)``;
* :func:`tau_reference`: the law of Bob's inter-pull interval ``τ``.

Arrays in, floats and arrays out; no goeformal object is needed (none is used). Needs
no hypothesis.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from goeformal.errors import InvalidArgument

__all__ = [
    "ATOL",
    "LOGLIK_RTOL",
    "ZERO_ATOL",
    "PathLeakage",
    "all_timing_policies",
    "average_reward",
    "bellman_residual",
    "blind_laws",
    "cesaro_average",
    "cesaro_law",
    "discounted_from_start",
    "entropy2",
    "exact_posteriors",
    "fannes_audenaert",
    "gth_stationary",
    "h2",
    "leak_tol",
    "leakage_of",
    "long_run_entropy",
    "matrix_powers",
    "path_leakage",
    "path_leakage_distribution",
    "per_step_chain",
    "per_step_posteriors",
    "pulls_of_path",
    "tau_reference",
    "tv",
]

#: Agreement between two exact computations carried out in floating point.
ATOL = 1e-9
#: "Exactly zero" for the stationary PP leakage (the brief's 1e-12).
ZERO_ATOL = 1e-12
#: Relative agreement of a log-likelihood with the log of an enumerated probability.
LOGLIK_RTOL = 1e-8


def leak_tol(h_mu: float, atol: float = ATOL) -> float:
    """Tolerance on a leakage ``1 - H(φ)/H(μ)``: an entropy error of ``atol`` bits divided
    by ``H(μ)`` (near-deterministic chains have ``H(μ)`` down to ~1e-5 bits, and
    leakages down to ~-5e4)."""
    return atol * max(1.0, 1.0 / h_mu)


# =========================================================================== references


def entropy2(p: np.ndarray) -> float:
    """Shannon entropy in bits, ``0 log 0 = 0``."""
    p = np.asarray(p, dtype=float)
    nz = p[p > 0]
    return float(-(nz * np.log2(nz)).sum())


def h2(x: float) -> float:
    """Binary entropy ``h2(x) = H((x, 1 - x))`` in bits.

    Parameters
    ----------
    x : float
        A probability in ``[0, 1]``.
    """
    return entropy2(np.array([x, 1.0 - x]))


def tv(p: ArrayLike, q: ArrayLike) -> float:
    """Total-variation distance ``½ Σ_i |p_i - q_i|`` of two laws on the same points.

    Parameters
    ----------
    p, q : array_like
        Probability vectors of the same length.
    """
    return float(0.5 * np.abs(np.asarray(p) - np.asarray(q)).sum())


def fannes_audenaert(t: float, k: int) -> float:
    """Fannes–Audenaert: ``|H(p) - H(q)| <= T log2(k - 1) + h2(T)`` for laws on ``k``
    points at total-variation distance ``T``, used in its monotone form (``log2 k`` for
    ``T > 1 - 1/k``, where the right side is no longer increasing)."""
    t = min(max(float(t), 0.0), 1.0)
    if t > 1.0 - 1.0 / k:
        return math.log2(k)
    return t * (math.log2(k - 1) if k > 1 else 0.0) + h2(t)


def blind_laws(P: np.ndarray, mu0: np.ndarray, m_max: int) -> np.ndarray:
    """``μ0 P^m`` for ``m = 0..m_max``."""
    out = np.empty((m_max + 1, P.shape[0]))
    out[0] = mu0
    for m in range(1, m_max + 1):
        out[m] = out[m - 1] @ P
    return out


def exact_posteriors(
    P: np.ndarray, mu0: np.ndarray, sigma: np.ndarray, pulls: np.ndarray
) -> tuple[np.ndarray, float]:
    """``(Pr(s(m) = . | y(0..n)) for m = 0..n, Pr(y(0..n)))`` by enumerating the state
    paths that produce ``pulls`` (Bob pulls at 0, then ``σ(s)`` steps after receiving
    ``s``). Raises :class:`~goeformal.errors.InvalidArgument` if no path produces the
    pattern."""
    y = np.asarray(pulls, dtype=bool)
    n, S = y.size - 1, P.shape[0]
    post = np.zeros((n + 1, S))
    total = 0.0
    path = [0] * (n + 1)

    def visit(t: int, s: int, p: float, nxt: int) -> None:
        nonlocal total
        if bool(y[t]) != (t == nxt):
            return
        if t == nxt:
            nxt = t + int(sigma[s])
        path[t] = s
        if t == n:
            post[np.arange(n + 1), path] += p
            total += p
            return
        for s2 in np.flatnonzero(P[s] > 0):
            visit(t + 1, int(s2), p * P[s, s2], nxt)

    for s0 in np.flatnonzero(mu0 > 0):
        visit(0, int(s0), float(mu0[s0]), 0)
    if total <= 0:
        raise InvalidArgument("pulls", f"the pattern {y.astype(int).tolist()} has probability 0")
    return post / total, total


def leakage_of(beliefs: np.ndarray, h_mu: float) -> float:
    """``max_d 1 - H(φ(n; d)) / H(μ)`` (the maximum *value*, erratum 2)."""
    return max(1.0 - entropy2(b) / h_mu for b in np.atleast_2d(beliefs))


def path_leakage(
    P: ArrayLike, mu0: ArrayLike, sigma: ArrayLike, pulls: ArrayLike, D: int, h_mu: float
) -> float:
    """``L_E(n; D)`` at the last step of ``pulls`` from :func:`exact_posteriors`."""
    post, _ = exact_posteriors(P, mu0, sigma, pulls)
    n = len(pulls) - 1
    return leakage_of(post[[n - d for d in range(min(D, n) + 1)]], h_mu)


# -- Bob's MDP as a Markov reward chain over (s, Δ), Δ = 1..σ(s)


def matrix_powers(P: np.ndarray, k: int) -> np.ndarray:
    """``P^0 .. P^k`` by repeated multiplication, shape ``(k + 1, n, n)``.

    Parameters
    ----------
    P : ndarray
        Square matrix ``(n, n)``.
    k : int
        Highest power, ``k >= 0``.
    """
    out = [np.eye(P.shape[0])]
    for _ in range(k):
        out.append(out[-1] @ P)
    return np.array(out)


def per_step_chain(
    P: np.ndarray, beta: float, sigma: ArrayLike
) -> tuple[np.ndarray, np.ndarray, dict[tuple[int, int], int]]:
    """``(M, r, index)``: one step of time per transition. State ``(s, Δ)``: if
    ``Δ < σ(s)`` Bob guesses (reward ``max_j (P^Δ)_{s,j}``) and moves to ``(s, Δ + 1)``;
    at ``Δ = σ(s)`` he pulls (reward ``1 - β``) and moves to ``(s', 1)``,
    ``s' ~ (P^Δ)_{s,.}``."""
    S = P.shape[0]
    Pk = matrix_powers(P, int(max(sigma)))
    index = {}
    for s in range(S):
        for d in range(1, int(sigma[s]) + 1):
            index[(s, d)] = len(index)
    M = np.zeros((len(index), len(index)))
    r = np.zeros(len(index))
    for (s, d), i in index.items():
        if d < sigma[s]:
            r[i] = Pk[d, s].max()
            M[i, index[(s, d + 1)]] = 1.0
        else:
            r[i] = 1.0 - beta
            for s2 in range(S):
                M[i, index[(s2, 1)]] += Pk[d, s, s2]
    return M, r, index


def _closed_classes(M: np.ndarray) -> list[list[int]]:
    k = M.shape[0]
    reach = (M > 0) | np.eye(k, dtype=bool)
    for _ in range(max(1, math.ceil(math.log2(k)) + 1)):
        reach = reach | ((reach.astype(int) @ reach.astype(int)) > 0)
    rec = [x for x in range(k) if all(reach[y, x] for y in np.flatnonzero(reach[x]))]
    classes: list[list[int]] = []
    for x in rec:
        if not any(x in c for c in classes):
            classes.append([y for y in rec if reach[x, y] and reach[y, x]])
    return classes


def gth_stationary(Q: np.ndarray) -> np.ndarray:
    """Stationary law of an irreducible stochastic block by the Grassmann–Taksar–Heyman
    state reduction: no subtraction, so every entry keeps its relative accuracy even on
    near-decomposable (near-deterministic) chains, where a linear solve loses digits
    (an ``lstsq`` reference was off by 5e-9 relative there)."""
    A = np.array(Q, dtype=float)
    n = A.shape[0]
    for k in range(n - 1, 0, -1):
        out = A[k, :k].sum()  # the rate of leaving k towards the states not yet removed
        A[:k, k] /= out
        A[:k, :k] += np.outer(A[:k, k], A[k, :k])
    pi = np.zeros(n)
    pi[0] = 1.0
    for k in range(1, n):
        pi[k] = pi[:k] @ A[:k, k]
    return pi / pi.sum()


def cesaro_law(M: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """``lim (1/N) sum_{t<N} x0 M^t``: on each closed class its stationary law, weighted by
    the probability of absorption into it from ``x0``."""
    k = M.shape[0]
    classes = _closed_classes(M)
    rec = set(itertools.chain.from_iterable(classes))
    trans = [x for x in range(k) if x not in rec]
    x0 = np.asarray(x0, dtype=float)
    law = np.zeros(k)
    for c in classes:
        pi = gth_stationary(M[np.ix_(c, c)])
        w = x0[c].sum()
        if trans:
            T = M[np.ix_(trans, trans)]
            R = M[np.ix_(trans, c)].sum(axis=1)
            w += x0[trans] @ np.linalg.solve(np.eye(len(trans)) - T, R)
        law[c] += w * pi
    # The absorption probabilities from a start sum to 1; in floating point they may not
    # (a transient state that leaves with probability ~1e-6 amplifies the round-off of its
    # row sum a million times): renormalise.
    return law / law.sum()


def cesaro_average(M: np.ndarray, x0: np.ndarray, r: np.ndarray) -> float:
    """``lim (1/N) sum_{t<N} x0 M^t r``."""
    return float(cesaro_law(M, x0) @ r)


def long_run_entropy(P: np.ndarray, mu0: np.ndarray) -> float:
    """``H(μ)`` in bits, ``μ`` the long-run law of the chain from ``μ0`` (the stationary law
    when it is unique): the normaliser of the leakage, computed here."""
    return entropy2(cesaro_law(np.asarray(P, dtype=float), np.asarray(mu0, dtype=float)))


def per_step_posteriors(
    P: ArrayLike, mu0: ArrayLike, sigma: ArrayLike, pulls: ArrayLike, D: int
) -> list[np.ndarray]:
    """For every ``n``: ``Pr(s(n - d) = . | y(0..n))`` for ``d = 0..min(D, n)`` (rows), by
    forward–backward on the per-step HMM written here from the definition
    (``proofs/per_step_hmm.md``): hidden ``z = (s, c)``, ``c`` the steps until Bob's next
    pull; ``c(0) = 0``, ``s(0) ~ μ0``; ``(x, c) -> (x', c')`` with probability ``P[x, x']``
    and ``c' = σ(x) - 1`` if ``c = 0`` else ``c - 1``; ``y(t) = [c(t) = 0]``. Raises
    :class:`~goeformal.errors.InvalidArgument` if the pattern has probability 0."""
    P = np.asarray(P, dtype=float)
    S = P.shape[0]
    T = int(max(sigma))
    Z = S * T
    A = np.zeros((Z, Z))
    for x in range(S):
        for c in range(T):
            c2 = int(sigma[x]) - 1 if c == 0 else c - 1
            A[x * T + c, np.arange(S) * T + c2] = P[x]
    pull_now = (np.arange(Z) % T) == 0
    y = np.asarray(pulls, dtype=bool)
    emit = [pull_now if v else ~pull_now for v in y]
    alpha = np.zeros(Z)
    alpha[np.arange(S) * T] = mu0
    alphas = []
    out = []
    for n in range(y.size):
        if n:
            alpha = alpha @ A
        alpha = alpha * emit[n]
        total = alpha.sum()
        if total <= 0:
            raise InvalidArgument(
                "pulls", f"the pattern {y[: n + 1].astype(int).tolist()} has probability 0"
            )
        alpha = alpha / total
        alphas.append(alpha)
        beta = np.ones(Z)
        rows = []
        for m in range(n, max(n - D, 0) - 1, -1):
            if m < n:
                beta = A @ (emit[m + 1] * beta)
                beta = beta / beta.max()
            g = (alphas[m] * beta).reshape(S, T).sum(axis=1)
            rows.append(g / g.sum())
        out.append(np.array(rows))
    return out


def _start(index: dict[tuple[int, int], int], mu0: ArrayLike) -> np.ndarray:
    x0 = np.zeros(len(index))
    for s, p in enumerate(mu0):
        x0[index[(s, 1)]] = p
    return x0


def average_reward(P: np.ndarray, mu0: ArrayLike, beta: float, sigma: ArrayLike) -> float:
    """Long-run average reward per step of timing policy ``σ`` (Cesàro limit)."""
    M, r, index = per_step_chain(P, beta, sigma)
    return cesaro_average(M, _start(index, mu0), r)


def discounted_from_start(
    P: np.ndarray, mu0: ArrayLike, beta: float, gamma: float, sigma: ArrayLike
) -> float:
    """``E sum_n γ^n r(n)`` from step 0 (a pull of ``s(0) ~ μ0``, reward ``1 - β``)."""
    M, r, index = per_step_chain(P, beta, sigma)
    V = np.linalg.solve(np.eye(len(r)) - gamma * M, r)
    return (1.0 - beta) + gamma * float(_start(index, mu0) @ V)


def bellman_residual(
    P: np.ndarray, beta: float, gamma: float, t_max: int, V: np.ndarray
) -> float:
    """``||T V - V||_inf`` for Bob's optimality operator on the ``(n, t_max)`` table."""
    S = P.shape[0]
    Pk = matrix_powers(P, t_max)
    TV = np.empty_like(V)
    for s in range(S):
        for d in range(1, t_max + 1):
            pull = 1.0 - beta + gamma * float(Pk[d, s] @ V[:, 0])
            wait = Pk[d, s].max() + gamma * V[s, d] if d < t_max else -np.inf
            TV[s, d - 1] = max(pull, wait)
    return float(np.abs(TV - V).max())



def tau_reference(
    P: ArrayLike, mu0: ArrayLike, sigma: ArrayLike, t_max: int
) -> tuple[np.ndarray, np.ndarray]:
    """``(ν, law of τ)`` from the definitions (docs/model.md): the chain of received
    states ``Q[s, ·] = (P^σ(s))[s, ·]`` (numpy matrix powers), its long-run law ``ν`` from
    ``μ0`` (:func:`cesaro_law`: stationary law of each closed class, weighted by the
    probability of absorption into it), and ``Pr(τ = k) = Σ_s ν(s) [σ(s) = k]``."""
    P = np.asarray(P, dtype=float)
    sigma = np.asarray(sigma)
    Q = np.array([np.linalg.matrix_power(P, int(k))[s] for s, k in enumerate(sigma)])
    nu = cesaro_law(Q, np.asarray(mu0, dtype=float))
    law = np.zeros(t_max)
    for s, k in enumerate(sigma):
        law[int(k) - 1] += nu[s]
    return nu, law


def all_timing_policies(n: int, t_max: int) -> Iterator[np.ndarray]:
    """Every ``σ ∈ {1..t_max}^n``."""
    for sig in itertools.product(range(1, t_max + 1), repeat=n):
        yield np.array(sig)



def pulls_of_path(path: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Bob's pulls on a state path (written here from the definition: pull at step 0,
    then ``σ(s)`` steps after each received ``s``)."""
    y = np.zeros(len(path), dtype=bool)
    t = 0
    while t < len(path):
        y[t] = True
        t += int(sigma[path[t]])
    return y


def _chooser_pulls(chooser: Callable, path: tuple[int, ...]) -> tuple[int, ...]:
    """Pull steps of a history-dependent Bob on ``path``: pull at 0, then ``τ`` steps after
    each pull, ``τ = chooser(pull steps so far, received states so far)``."""
    times, states = [0], [path[0]]
    n = len(path) - 1
    while True:
        t = times[-1] + int(chooser(tuple(times), tuple(states)))
        if t > n:
            return tuple(times)
        times.append(t)
        states.append(path[t])


@dataclass(frozen=True)
class PathLeakage:
    """One pull pattern of :func:`path_leakage_distribution`: its probability, Eve's
    leakage ``L_E(n; D)`` on it (``None`` if Eve's model gives it probability 0) and the
    probability that her guess of ``s(n - D)`` is right on it (``(low, high)`` over the
    states tied for her MAP guess to within ``1e-9``; ``None`` while ``n < D``)."""

    prob: float
    value: float | None
    correct: tuple[float, float] | None


def _path_joints(
    P: np.ndarray, mu0: np.ndarray, chooser: Callable, n: int, D: int
) -> dict[tuple[int, ...], np.ndarray]:
    """``{pattern: J}`` with ``J[d, x] = Pr(y(0..n) = pattern, s(n - d) = x)``,
    ``d = 0..min(D, n)``, by enumerating every state path of positive probability."""
    S = P.shape[0]
    k = min(D, n) + 1
    out: dict[tuple[int, ...], np.ndarray] = {}
    for path in itertools.product(range(S), repeat=n + 1):
        p = float(mu0[path[0]])
        for a, b in itertools.pairwise(path):
            p *= float(P[a, b])
        if p == 0:
            continue
        J = out.setdefault(_chooser_pulls(chooser, path), np.zeros((k, S)))
        for d in range(k):
            J[d, path[n - d]] += p
    return out


def path_leakage_distribution(
    P: ArrayLike,
    mu0: ArrayLike,
    chooser: Callable,
    n: int,
    D: int,
    *,
    believed: ArrayLike | None = None,
) -> dict[tuple[int, ...], PathLeakage]:
    """The exact law of ``L_E(n; D)`` over the pull patterns of a history-dependent Bob
    ``chooser(pull_times, states) -> τ``, by enumerating all ``|S|^(n+1)`` state paths.

    Eve knows the chooser (``believed=None``), or believes Bob follows the stationary
    policy ``believed`` (an array ``σ``): her beliefs are then the posteriors of that
    model, from a second enumeration. ``H(μ)`` is :func:`long_run_entropy` of ``(P, μ0)``.
    """
    P = np.asarray(P, dtype=float)
    mu0 = np.asarray(mu0, dtype=float)
    h = long_run_entropy(P, mu0)
    true = _path_joints(P, mu0, chooser, n, D)
    if believed is None:
        seen = true
    else:
        sig = [int(v) for v in np.asarray(believed).ravel()]
        seen = _path_joints(P, mu0, lambda times, states: sig[states[-1]], n, D)
    out = {}
    for pattern, J in true.items():
        B = seen.get(pattern)
        value = correct = None
        if B is not None and B.sum() > 0:
            rows = B / B.sum(axis=1, keepdims=True)
            value = leakage_of(rows, h)
            if n >= D:
                guess = rows[D]
                tied = np.flatnonzero(guess >= guess.max() - ATOL)
                correct = (float(J[D, tied].min()), float(J[D, tied].max()))
        out[pattern] = PathLeakage(float(J[0].sum()), value, correct)
    return out
