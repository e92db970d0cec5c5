"""The properties checked in ``checks/``, as plain functions.

Each ``prop_*`` function takes the objects under test (a source, a policy, a pull
pattern, a problem) and, as keyword arguments, the implementations it exercises
(defaulting to goeformal's), and raises ``AssertionError`` with the offending numbers
when the property fails. The ``@given`` wrappers in ``check_*.py`` call them on drawn
inputs; ``checks/test_mutants.py`` calls them with deliberately broken implementations
to show that each one can fail.

The references the properties compare against are written here from the definitions
(Sec. II–III of the paper and ``docs/model.md``), sharing no code path with goeformal:

* :func:`exact_posteriors`: ``Pr(s(m) | y(0..n))`` by depth-first enumeration of the state
  paths consistent with the pulls;
* :func:`blind_laws`: ``μ0 P^m``;
* :func:`fannes_audenaert`: the sharp continuity bound of the entropy;
* :func:`cesaro_law`: the long-run (Cesàro) law of a finite chain from a start, and
  :func:`long_run_entropy`, ``H(μ)`` of it (the leakage's normaliser);
* :func:`per_step_posteriors`: forward–backward on the per-step HMM ``z = (s, c)`` built
  here from ``P`` and ``σ`` (``proofs/per_step_hmm.md``);
* :func:`per_step_chain`, :func:`cesaro_average`, :func:`discounted_from_start`,
  :func:`bellman_residual`: Bob's MDP as a plain Markov reward chain over ``(s, Δ)``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np
from hypothesis import assume

import goeformal.eavesdropping as ev
import goeformal.scheduling as sch
from goeformal.chains import MarkovSource, mixing_time

from .strategies import pulls_of_path

#: Agreement between two exact computations carried out in floating point.
ATOL = 1e-9
#: "Exactly zero" for the stationary PP leakage (the brief's 1e-12).
ZERO_ATOL = 1e-12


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
    return entropy2(np.array([x, 1.0 - x]))


def tv(p: np.ndarray, q: np.ndarray) -> float:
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
    ``s``). Raises ``AssertionError`` if no path produces the pattern."""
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
    assert total > 0, f"the pattern {y.astype(int).tolist()} has probability 0"
    return post / total, total


def leakage_of(beliefs: np.ndarray, h_mu: float) -> float:
    """``max_d 1 - H(φ(n; d)) / H(μ)`` (the maximum *value*, erratum 2)."""
    return max(1.0 - entropy2(b) / h_mu for b in np.atleast_2d(beliefs))


def exact_leakage(P, mu0, sigma, pulls, D: int, h_mu: float) -> float:
    """``L_E(n; D)`` at the last step of ``pulls`` from :func:`exact_posteriors`."""
    post, _ = exact_posteriors(P, mu0, sigma, pulls)
    n = len(pulls) - 1
    return leakage_of(post[[n - d for d in range(min(D, n) + 1)]], h_mu)


# -- Bob's MDP as a Markov reward chain over (s, Δ), Δ = 1..σ(s)


def matrix_powers(P: np.ndarray, k: int) -> np.ndarray:
    out = [np.eye(P.shape[0])]
    for _ in range(k):
        out.append(out[-1] @ P)
    return np.array(out)


def per_step_chain(P, beta, sigma):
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


def per_step_posteriors(P, mu0, sigma, pulls, D: int) -> list[np.ndarray]:
    """For every ``n``: ``Pr(s(n - d) = . | y(0..n))`` for ``d = 0..min(D, n)`` (rows), by
    forward–backward on the per-step HMM written here from the definition
    (``proofs/per_step_hmm.md``): hidden ``z = (s, c)``, ``c`` the steps until Bob's next
    pull; ``c(0) = 0``, ``s(0) ~ μ0``; ``(x, c) -> (x', c')`` with probability ``P[x, x']``
    and ``c' = σ(x) - 1`` if ``c = 0`` else ``c - 1``; ``y(t) = [c(t) = 0]``. Raises
    ``AssertionError`` if the pattern has probability 0."""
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
        assert total > 0, f"the pattern {y[: n + 1].astype(int).tolist()} has probability 0"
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


def _start(index, mu0) -> np.ndarray:
    x0 = np.zeros(len(index))
    for s, p in enumerate(mu0):
        x0[index[(s, 1)]] = p
    return x0


def average_reward(P, mu0, beta, sigma) -> float:
    """Long-run average reward per step of timing policy ``σ`` (Cesàro limit)."""
    M, r, index = per_step_chain(P, beta, sigma)
    return cesaro_average(M, _start(index, mu0), r)


def discounted_from_start(P, mu0, beta, gamma, sigma) -> float:
    """``E sum_n γ^n r(n)`` from step 0 (a pull of ``s(0) ~ μ0``, reward ``1 - β``)."""
    M, r, index = per_step_chain(P, beta, sigma)
    V = np.linalg.solve(np.eye(len(r)) - gamma * M, r)
    return (1.0 - beta) + gamma * float(_start(index, mu0) @ V)


def bellman_residual(P, beta, gamma, t_max, V) -> float:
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


# =========================================================================== Theorem 2


def prop_pp_blind(
    source: MarkovSource,
    period: int,
    t_max: int,
    D: int,
    path: np.ndarray,
    *,
    periodic: Callable = sch.TimingPolicy.periodic,
    trace: Callable = ev.leakage_trace,
    tracker: type = ev.EveTracker,
) -> None:
    """Under periodic polling the pull pattern does not depend on the path, Eve's
    smoothed beliefs are the blind laws ``μ0 P^(n-d)`` and the leakage is
    ``max_d 1 - H(μ0 P^(n-d)) / H(μ)`` (proofs/theorem2_periodic_polling.md, Lemma 1)."""
    policy = periodic(period, source.n_states, t_max)
    y = pulls_of_path(np.asarray(path), policy.sigma)
    n = y.size - 1
    expected = np.arange(n + 1) % period == 0
    assert np.array_equal(y, expected), (
        f"PP pulls depend on the path: {y.astype(int).tolist()} != {expected.astype(int).tolist()}"
    )
    model = ev.EveModel(source, policy)
    laws = blind_laws(source.P, source.mu0, n)
    t = tracker(model, D)
    for step in range(n + 1):
        if step:
            t.observe(bool(y[step]))
        bel = t.beliefs()
        want = laws[[step - d for d in range(min(D, step) + 1)]]
        err = float(np.abs(bel - want).max())
        assert err <= ATOL, f"n={step}: PP belief differs from μ0 P^(n-d) by {err:.3g}"
    L = trace(model, y, D).leakage
    h = long_run_entropy(source.P, source.mu0)
    for step in range(n + 1):
        want = leakage_of(laws[[step - d for d in range(min(D, step) + 1)]], h)
        assert abs(L[step] - want) <= leak_tol(h), f"n={step}: L={L[step]!r} != blind {want!r}"


def fa_leakage_bound(P, mu0, mu, n: int, D: int) -> float:
    """``max_{d <= min(D, n)} FA(TV(μ0 P^(n-d), μ)) / H(μ)``."""
    laws = blind_laws(P, mu0, n)
    h = entropy2(mu)
    return max(
        fannes_audenaert(tv(laws[n - d], mu), P.shape[0]) / h for d in range(min(D, n) + 1)
    )


def prop_pp_fannes_bound(
    source: MarkovSource,
    mu: np.ndarray,
    period: int,
    D: int,
    n: int,
    *,
    periodic: Callable = sch.TimingPolicy.periodic,
    trace: Callable = ev.leakage_trace,
    bound: Callable = fa_leakage_bound,
) -> None:
    """``|L_E(m; D)| <= max_d FA(TV(μ0 P^(m-d), μ)) / H(μ)`` at every ``m <= n`` under PP."""
    policy = periodic(period, source.n_states, period)
    y = np.arange(n + 1) % period == 0
    L = trace(ev.EveModel(source, policy), y, D).leakage
    tol = leak_tol(entropy2(mu))
    for m in range(n + 1):
        b = bound(source.P, source.mu0, mu, m, D)
        assert abs(L[m]) <= b + tol, f"n={m}: |L|={abs(L[m])!r} > Fannes–Audenaert bound {b!r}"


def prop_fannes_audenaert(p, q, *, bound: Callable = fannes_audenaert) -> None:
    """``|H(p) - H(q)| <= FA(TV(p, q))`` (Audenaert 2007, classical case)."""
    gap = abs(entropy2(p) - entropy2(q))
    b = bound(tv(p, q), len(p))
    assert gap <= b + ZERO_ATOL, f"|ΔH| = {gap!r} > bound {b!r} for p={p}, q={q}"


def blind_settling_time(P, mu0, mu, eps: float, cap: int) -> int | None:
    """First ``m`` with ``TV(μ0 P^m, μ) <= eps`` (then it stays below: TV to a
    stationary law is non-increasing along the chain); ``None`` beyond ``cap``."""
    x = np.asarray(mu0, dtype=float)
    for m in range(cap + 1):
        if tv(x, mu) <= eps:
            return m
        x = x @ P
    return None


def prop_pp_vanishes(
    source: MarkovSource,
    mu: np.ndarray,
    period: int,
    D: int,
    eps: float,
    *,
    cap: int = 400,
    periodic: Callable = sch.TimingPolicy.periodic,
    trace: Callable = ev.leakage_trace,
) -> None:
    """Ergodic chain, PP: once ``n - D`` passes the time ``m*`` at which the blind law is
    within ``eps`` of ``μ`` (at most the mixing time ``t_mix(eps)``), the leakage stays
    below ``FA(eps) / H(μ)``."""
    m_star = blind_settling_time(source.P, source.mu0, mu, eps, cap)
    assert m_star is not None, f"μ0 P^m did not reach TV <= {eps} within {cap} steps"
    t_mix = mixing_time(source.P, eps)
    assert m_star <= t_mix, f"settling time {m_star} > mixing time {t_mix} (worst start)"
    policy = periodic(period, source.n_states, period)
    N = m_star + D + 2 * period
    y = np.arange(N + 1) % period == 0
    L = trace(ev.EveModel(source, policy), y, D).leakage
    b = fannes_audenaert(eps, source.n_states) / entropy2(mu)
    tail = L[m_star + D :]
    assert np.all(np.abs(tail) <= b + leak_tol(entropy2(mu))), (
        f"leakage {float(np.abs(tail).max())!r} after n = m* + D = {m_star + D} exceeds {b!r}"
    )


def prop_pp_zero_from_stationary(
    source: MarkovSource,
    period: int,
    D: int,
    n: int,
    *,
    periodic: Callable = sch.TimingPolicy.periodic,
    trace: Callable = ev.leakage_trace,
) -> None:
    """``μ0 = μ`` (any chain, μ0 stationary): PP leaks exactly nothing at every step
    (to ``1e-12``, i.e. ``1e-12`` bits of entropy over ``H(μ)`` when ``H(μ) < 1``)."""
    policy = periodic(period, source.n_states, period)
    y = np.arange(n + 1) % period == 0
    L = trace(ev.EveModel(source, policy), y, D).leakage
    tol = leak_tol(source.stationary_entropy, ZERO_ATOL)
    assert np.all(np.abs(L) <= tol), f"max |L| = {float(np.abs(L).max())!r} from μ0 = μ"


def cyclic_masses(labels, mu0) -> np.ndarray:
    d = max(labels) + 1
    return np.bincount(np.asarray(labels), weights=np.asarray(mu0), minlength=d)


def periodic_limit_leakage(P, mu0, labels, mu, tol: float = 1e-13, cap: int = 20_000):
    """``(N, L_inf)``: ``N`` such that ``μ0 P^m`` has converged (to ``tol``) to its limit
    cycle ``ν_0..ν_{d-1}`` for ``m >= N - d``, and ``L_inf = max_r 1 - H(ν_r) / H(μ)``,
    the limit of ``L_E(n; D)`` for ``D >= d - 1`` (computed here)."""
    d = max(labels) + 1
    x = np.asarray(mu0, dtype=float)
    hist = [x]
    for m in range(1, cap):
        x = x @ P
        hist.append(x)
        if m >= 2 * d and np.abs(hist[-1] - hist[-1 - d]).max() < tol:
            cyc = hist[-d:]
            return m, max(1.0 - entropy2(v) / entropy2(mu) for v in cyc)
    raise AssertionError(f"μ0 P^m has no limit cycle within {cap} steps")


def prop_periodic_dichotomy(
    source: MarkovSource,
    labels,
    period: int,
    *,
    periodic: Callable = sch.TimingPolicy.periodic,
    trace: Callable = ev.leakage_trace,
) -> None:
    """Irreducible chain of period ``d``, PP, ``D = d - 1``: ``L_E(n; D)`` tends to
    ``L_inf = max_r 1 - H(ν_r) / H(μ)``, and ``L_inf = 0`` iff ``μ0`` puts mass ``1/d`` on
    every cyclic class (proofs/theorem2_periodic_polling.md, Theorem 2(c))."""
    d = max(labels) + 1
    D = d - 1
    mu = cesaro_law(source.P, source.mu0)
    N, L_inf = periodic_limit_leakage(source.P, source.mu0, labels, mu)
    policy = periodic(period, source.n_states, period)
    y = np.arange(N + 1) % period == 0
    L = trace(ev.EveModel(source, policy), y, D).leakage
    assert abs(L[-1] - L_inf) <= 1e-8, f"L(N={N}) = {L[-1]!r} but the limit cycle gives {L_inf!r}"
    masses = cyclic_masses(labels, source.mu0)
    balanced = bool(np.abs(masses - 1.0 / d).max() <= 1e-12)
    if balanced:
        assert abs(L_inf) <= 1e-9, f"balanced class masses {masses} but L_inf = {L_inf!r}"
    else:
        assert L_inf > 1e-9, f"unbalanced class masses {masses} but L_inf = {L_inf!r} <= 0"


def pp_tail_leakage(source: MarkovSource, period: int, D: int, n: int, window: int) -> float:
    """``min_{n <= m < n + window} L_E(m; D)`` under PP (used by the counterexample
    search: a leakage that tends to 0 has this tending to 0 too)."""
    policy = sch.TimingPolicy.periodic(period, source.n_states, period)
    y = np.arange(n + window) % period == 0
    return float(ev.leakage_trace(ev.EveModel(source, policy), y, D).leakage[n:].min())


# =========================================================================== smoothing


def prop_posteriors_are_distributions(model, pulls, *, smoother: Callable = ev.smooth) -> None:
    post = np.asarray(smoother(model, pulls).posteriors)
    assert post.shape == (len(pulls), model.n_states), f"shape {post.shape}"
    assert np.all(post >= -ATOL), f"negative posterior {float(post.min())!r}"
    assert np.allclose(post.sum(axis=1), 1.0, atol=ATOL), f"row sums {post.sum(axis=1)}"


def prop_smoother_exact(model, pulls, *, smoother: Callable = ev.smooth) -> None:
    """The smoother equals the path enumeration, and its log-likelihood is
    ``log Pr(y(0..n))``."""
    want, like = exact_posteriors(model.source.P, model.source.mu0, model.policy.sigma, pulls)
    res = smoother(model, pulls)
    err = float(np.abs(np.asarray(res.posteriors) - want).max())
    assert err <= ATOL, f"smoother off the exact posteriors by {err:.3g}"
    assert abs(res.loglik - math.log(like)) <= 1e-8 * max(1.0, abs(math.log(like))), (
        f"loglik {res.loglik!r} != log Pr(y) = {math.log(like)!r}"
    )


def prop_oracle_exact(model, pulls, *, oracle: Callable = ev.brute_force_posteriors) -> None:
    """goeformal's brute-force oracle equals the enumeration written here."""
    want, _ = exact_posteriors(model.source.P, model.source.mu0, model.policy.sigma, pulls)
    err = float(np.abs(oracle(model, pulls) - want).max())
    assert err <= ATOL, f"oracle off the exact posteriors by {err:.3g}"


def prop_per_step_hmm_exact(
    model,
    pulls,
    *,
    builder: Callable = ev.per_step_hmm,
    fb: Callable = ev.per_step_forward_backward,
) -> None:
    """Forward–backward on the per-step HMM gives the exact posteriors and likelihood."""
    want, like = exact_posteriors(model.source.P, model.source.mu0, model.policy.sigma, pulls)
    try:
        post, loglik = fb(builder(model), pulls)
    except ev.ImpossibleObservationError as exc:
        post, loglik, refusal = None, None, str(exc)
    assert post is not None, (
        f"per-step HMM refuses a pattern of probability {like!r}: {refusal}"
    )
    err = float(np.abs(post - want).max())
    assert err <= ATOL, f"per-step HMM off the exact posteriors by {err:.3g}"
    assert abs(loglik - math.log(like)) <= 1e-8 * max(1.0, abs(math.log(like)))


def prop_per_step_joint_law(model, n: int, *, builder: Callable = ev.per_step_hmm) -> None:
    """The per-step HMM reproduces the joint law of (states, pulls) on ``0..n``: for every
    state path ``s``, the HMM gives ``(s, y(s))`` the probability ``μ0(s0) Π P`` and every
    other pull pattern probability 0 (proofs/per_step_hmm.md)."""
    hmm = builder(model)
    P, mu0, sig = model.source.P, model.source.mu0, model.policy.sigma
    S, T = model.n_states, model.t_max
    x_of = np.arange(S * T) // T
    for path in itertools.product(range(S), repeat=n + 1):
        p = mu0[path[0]] * np.prod([P[a, b] for a, b in itertools.pairwise(path)])
        y = pulls_of_path(np.asarray(path), sig)
        # joint mass of (s-path, y) and of the s-path alone, by a masked forward pass
        a_all = hmm.start * (x_of == path[0])
        a_y = a_all * hmm.emission[:, int(y[0])]
        for t in range(1, n + 1):
            mask = x_of == path[t]
            a_all = (a_all @ hmm.transition) * mask
            a_y = (a_y @ hmm.transition) * mask * hmm.emission[:, int(y[t])]
        assert abs(a_all.sum() - p) <= ATOL, f"path {path}: HMM mass {a_all.sum()!r} != {p!r}"
        assert abs(a_y.sum() - p) <= ATOL, (
            f"path {path}: HMM gives its pull pattern {y.astype(int).tolist()} mass "
            f"{a_y.sum()!r}, not {p!r}"
        )


def relabel(model, perm):
    """The same system with state ``i`` renamed: new state ``i`` is old state ``perm[i]``."""
    perm = np.asarray(perm)
    src = MarkovSource(model.source.P[np.ix_(perm, perm)], model.source.mu0[perm])
    pol = sch.TimingPolicy(model.policy.sigma[perm], model.t_max)
    return ev.EveModel(src, pol)


def prop_relabelling_invariant(
    model, pulls, perm, D: int, *, smoother: Callable = ev.smooth, trace=ev.leakage_trace
) -> None:
    """Renaming the states permutes the posteriors and leaves the leakage unchanged."""
    other = relabel(model, perm)
    a = np.asarray(smoother(model, pulls).posteriors)
    b = np.asarray(smoother(other, pulls).posteriors)
    err = float(np.abs(b - a[:, np.asarray(perm)]).max())
    assert err <= ATOL, f"relabelled posteriors differ by {err:.3g}"
    la, lb = trace(model, pulls, D).leakage, trace(other, pulls, D).leakage
    tol = leak_tol(model.mu_entropy)
    assert np.allclose(la, lb, atol=tol, rtol=0), f"leakage {la} != relabelled {lb}"


def prop_leakage_exact_and_in_range(model, pulls, D: int, *, trace=ev.leakage_trace) -> None:
    """``L_E(n; D)`` at every ``n`` is the definition (max over the window of delays of the
    posteriors given the pulls *up to n*), and lies in ``[1 - log2|S| / H(μ), 1]``."""
    L = trace(model, pulls, D).leakage
    P, mu0, sig = model.source.P, model.source.mu0, model.policy.sigma
    h = long_run_entropy(P, mu0)
    lo = 1.0 - math.log2(model.n_states) / h
    for n in range(len(pulls)):
        want = exact_leakage(P, mu0, sig, pulls[: n + 1], D, h)
        assert abs(L[n] - want) <= leak_tol(h), f"n={n}: L={L[n]!r} != definition {want!r}"
        assert lo - leak_tol(h) <= L[n] <= 1.0 + ATOL, f"n={n}: L={L[n]!r} outside [{lo!r}, 1]"


def prop_long_trace_matches_per_step_hmm(
    model,
    pulls,
    D: int,
    *,
    trace: Callable = ev.leakage_trace,
    tracker: type = ev.EveTracker,
) -> None:
    """On long patterns (where the streaming tracker prunes old epochs), at every ``n`` the
    tracker's beliefs ``φ_E(n; d)``, ``d <= min(D, n)``, and ``L_E(n; D)`` equal those of
    forward–backward on the per-step HMM run on the prefix ``y(0..n)``
    (:func:`per_step_posteriors`, exact by ``proofs/per_step_hmm.md``)."""
    P, mu0, sig = model.source.P, model.source.mu0, model.policy.sigma
    ref = per_step_posteriors(P, mu0, sig, pulls, D)
    t = tracker(model, D)
    for n in range(len(pulls)):
        if n:
            t.observe(bool(pulls[n]))
        bel = np.asarray(t.beliefs())
        ok = bel.shape == ref[n].shape and bool(np.all(np.abs(bel - ref[n]) <= ATOL))
        assert ok, f"n={n}: tracker beliefs {bel.tolist()} != per-step HMM {ref[n].tolist()}"
    L = trace(model, pulls, D).leakage
    h = long_run_entropy(P, mu0)
    for n in range(len(pulls)):
        want = leakage_of(ref[n], h)
        assert abs(L[n] - want) <= leak_tol(h), f"n={n}: L={L[n]!r} != per-step HMM {want!r}"


def prop_mean_leakage_nonnegative_from_stationary(
    model, n: int, D: int, *, distribution: Callable = ev.leakage_distribution
) -> None:
    """From ``μ0 = μ``, ``E[L_E(n; D)] >= 0`` over Eve's observations (concavity of H:
    ``E H(φ) <= H(E φ) = H(μ)`` for each delay), even though single patterns can give a
    negative leakage."""
    dist = distribution(model, n, D)
    assert abs(dist.probs.sum() - 1.0) <= ATOL, f"pattern probabilities sum to {dist.probs.sum()}"
    tol = leak_tol(model.mu_entropy)
    assert dist.mean >= -tol, f"mean leakage {dist.mean!r} < 0 from the stationary law"


def silence_is_uninformative(P, mu0, sigma, pulls) -> bool:
    """``[σ(s) > n - t_K]`` is constant on the support of the filter at the last pull
    ``t_K`` (computed here): the silence since ``t_K`` says nothing about ``s(t_K)``."""
    y = np.asarray(pulls, dtype=bool)
    n = y.size - 1
    tK = int(np.flatnonzero(y)[-1])
    fK, _ = exact_posteriors(P, mu0, sigma, y[: tK + 1])
    silence = np.asarray(sigma)[fK[tK] > 0] > n - tK
    return bool(silence.all() or not silence.any())


def prop_paper_exact_when_silence_uninformative(
    model, pulls, *, smoother: Callable = ev.smooth
) -> None:
    """``smoother="paper"`` is exact at the pull epochs whenever the silence since the last
    pull is uninformative, i.e. ``[σ(s) > n - t_K]`` is constant on the support of the
    filter at ``t_K`` (then the uniform ``b_K`` is the exact one up to a constant).
    Patterns with an informative silence are rejected (``assume``): the claim says
    nothing about them (erratum 4 is about them)."""
    P, mu0, sig = model.source.P, model.source.mu0, model.policy.sigma
    y = np.asarray(pulls, dtype=bool)
    assume(silence_is_uninformative(P, mu0, sig, y))
    want, _ = exact_posteriors(P, mu0, sig, y)
    got = np.asarray(smoother(model, y, smoother="paper").posteriors)
    epochs = np.flatnonzero(y)
    err = float(np.abs(got[epochs] - want[epochs]).max())
    assert err <= ATOL, f"paper's epoch posteriors off by {err:.3g} with uninformative silence"


def paper_error(model, pulls, where: str = "all") -> float:
    """Largest deviation of ``smoother="paper"`` from the exact posteriors at the pull
    epochs (``where="epochs"``), strictly between them (``"between"``) or anywhere."""
    P, mu0, sig = model.source.P, model.source.mu0, model.policy.sigma
    y = np.asarray(pulls, dtype=bool)
    want, _ = exact_posteriors(P, mu0, sig, y)
    got = np.asarray(ev.smooth(model, y, smoother="paper").posteriors)
    rows = {"all": np.ones(y.size, bool), "epochs": y, "between": ~y}[where]
    if where == "between":
        rows = rows & (np.arange(y.size) < np.flatnonzero(y)[-1])
    return float(np.abs(got[rows] - want[rows]).max()) if rows.any() else 0.0


def prop_paper_bridge_exact_iid(model, pulls, *, smoother: Callable = ev.smooth) -> None:
    """For an i.i.d. source (all rows of ``P`` equal) and a pattern ending with a pull, the
    paper's product-of-marginals bridge is exact (proofs/bridge.md, Corollary)."""
    P, mu0, sig = model.source.P, model.source.mu0, model.policy.sigma
    want, _ = exact_posteriors(P, mu0, sig, pulls)
    got = np.asarray(smoother(model, pulls, smoother="paper").posteriors)
    err = float(np.abs(got - want).max())
    assert err <= ATOL, f"paper bridge off by {err:.3g} on an i.i.d. source"


# =========================================================================== entropy of τ

#: Agreement of H(τ), the τ law and the epoch law with the reference below. Both sides
#: solve the same small (|S| <= 5) linear systems for the stationary law of the induced
#: chain, on chains with small-integer weights (no near-deterministic kind in
#: check_entropy's strategy); over 3000 drawn cases they differed by at most 3e-15.
#: Where a τ probability is ~1e-16 (round-off against an exact zero) the entropy term
#: ``p log2 p`` moves by ~1e-14 at most, so 1e-10 keeps four orders of margin while every
#: mutant in test_mutants.py is off by far more.
ENTROPY_TAU_ATOL = 1e-10


def tau_reference(P: np.ndarray, mu0: np.ndarray, sigma: np.ndarray, t_max: int):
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


def prop_entropy_tau(problem, policy, *, metrics: Callable = sch.policy_metrics) -> None:
    """``H(τ)``, the τ law and the epoch law equal the reference :func:`tau_reference`
    (``H(τ) = -Σ_k Pr(τ=k) log2 Pr(τ=k)``); and the bounds ``0 <= H(τ) <= log2 #{σ
    values}``, ``H(τ) <= H(epoch law)`` (τ is a function of the received state),
    ``H(τ) = 0`` for periodic polling."""
    met = metrics(problem, policy)
    H = met.entropy_tau
    nu, law = tau_reference(problem.source.P, problem.source.mu0, policy.sigma, problem.t_max)
    want = entropy2(law)
    assert abs(H - want) <= ENTROPY_TAU_ATOL, f"H(τ)={H!r} != reference {want!r}"
    err = float(np.abs(np.asarray(met.tau_law) - law).max())
    assert err <= ENTROPY_TAU_ATOL, f"τ law {met.tau_law} != reference {law} (off {err:.3g})"
    err = float(np.abs(np.asarray(met.epoch_law) - nu).max())
    assert err <= ENTROPY_TAU_ATOL, f"epoch law {met.epoch_law} != reference {nu} (off {err:.3g})"
    k = len(set(policy.sigma.tolist()))
    assert -ZERO_ATOL <= H <= math.log2(k) + ZERO_ATOL, f"H(τ)={H!r}, {k} distinct σ values"
    assert abs(float(np.sum(met.tau_law)) - 1.0) <= ATOL, f"τ law sums to {np.sum(met.tau_law)}"
    assert H <= entropy2(met.epoch_law) + ATOL, f"H(τ)={H!r} > H(epoch law)"
    if policy.is_periodic:
        assert abs(H) <= ZERO_ATOL, f"periodic policy with H(τ) = {H!r}"


# =========================================================================== MPI


def mpi_tolerance_bound(problem, tol: float) -> float:
    """``||T V - V|| < (1 + γ) tol / 2`` after the MacQueen midpoint shift, plus the
    round-off of values of order ``1 / (1 - γ)``."""
    return (1.0 + problem.gamma) * tol / 2 + 1e-12 / (1.0 - problem.gamma)


def prop_mpi_bellman(problem, *, solver: Callable = sch.solve_mpi, tol: float = sch.DEFAULT_TOL):
    res = solver(problem, tol=tol)
    assert res.success, f"MPI did not converge: {res.message}"
    P = problem.source.P
    r = bellman_residual(P, problem.beta, problem.gamma, problem.t_max, res.values)
    bound = mpi_tolerance_bound(problem, tol)
    assert r <= bound, f"Bellman residual {r:.3g} > {bound:.3g}"
    assert abs(res.bellman_residual - r) <= 1e-12 + 1e-9 * r, "reported residual is not T V - V"


def all_timing_policies(n: int, t_max: int):
    for sig in itertools.product(range(1, t_max + 1), repeat=n):
        yield np.array(sig)


def prop_mpi_optimal_discounted(problem, *, solver: Callable = sch.solve_mpi) -> None:
    """MPI's policy is optimal for the discounted criterion from ``μ0`` against every
    timing policy (so in particular every periodic one), up to MPI's ``eps``."""
    res = solver(problem)
    P, mu0, b, g = problem.source.P, problem.source.mu0, problem.beta, problem.gamma
    v = discounted_from_start(P, mu0, b, g, res.policy.sigma)
    slack = 2 * sch.DEFAULT_TOL + 1e-10 / (1 - g)
    for sig in all_timing_policies(problem.n_states, problem.t_max):
        w = discounted_from_start(P, mu0, b, g, sig)
        assert v >= w - slack, f"MPI σ={res.policy.sigma.tolist()} value {v!r} < σ={sig} {w!r}"


def prop_mpi_beats_periodic_discounted(problem, *, solver: Callable = sch.solve_mpi) -> None:
    """Talli et al. Th. 2, discounted reading: MPI >= every PP from the same start."""
    res = solver(problem)
    P, mu0, b, g = problem.source.P, problem.source.mu0, problem.beta, problem.gamma
    v = discounted_from_start(P, mu0, b, g, res.policy.sigma)
    slack = 2 * sch.DEFAULT_TOL + 1e-10 / (1 - g)
    for T in range(1, problem.t_max + 1):
        w = discounted_from_start(P, mu0, b, g, np.full(problem.n_states, T))
        assert v >= w - slack, f"MPI value {v!r} < PP(T={T}) value {w!r}"


def average_gap(problem, *, solver: Callable = sch.solve_mpi) -> float:
    """``avg(MPI) - max_T avg(PP_T)``, long-run average reward from ``μ0`` (here)."""
    res = solver(problem)
    P, mu0, b = problem.source.P, problem.source.mu0, problem.beta
    v = average_reward(P, mu0, b, res.policy.sigma)
    best = max(
        average_reward(P, mu0, b, np.full(problem.n_states, T))
        for T in range(1, problem.t_max + 1)
    )
    return v - best


def prop_metrics_match(problem, policy, *, metrics: Callable = sch.policy_metrics) -> None:
    """goeformal's exact long-run average reward and discounted value of a timing policy
    equal the per-step Markov-reward computation written here."""
    met = metrics(problem, policy)
    P, mu0, b, g = problem.source.P, problem.source.mu0, problem.beta, problem.gamma
    avg = average_reward(P, mu0, b, policy.sigma)
    assert abs(met.average_reward - avg) <= ATOL, f"average {met.average_reward!r} != {avg!r}"
    dv = discounted_from_start(P, mu0, b, g, policy.sigma)
    assert abs(met.discounted_value - dv) <= ATOL / (1 - g), (
        f"discounted {met.discounted_value!r} != {dv!r}"
    )


def prop_best_periodic(problem, *, best: Callable = sch.best_periodic) -> None:
    """``best_periodic`` maximises the long-run average reward over the periods."""
    pol, _ = best(problem)
    assert pol.is_periodic
    P, mu0, b = problem.source.P, problem.source.mu0, problem.beta
    avgs = [
        average_reward(P, mu0, b, np.full(problem.n_states, T))
        for T in range(1, problem.t_max + 1)
    ]
    got = average_reward(P, mu0, b, pol.sigma)
    assert got >= max(avgs) - ATOL, f"best_periodic avg {got!r} < max over T {max(avgs)!r}"
