"""Tests of goeformal.scheduling: validation, exact evaluation, MPI vs exact solvers,
policy metrics vs Monte Carlo, and MPI vs periodic polling on the paper grid.

References are computed independently in the test: matrix powers, a dense (s, Δ)
value solve, an own Bellman operator, exhaustive enumeration, closed forms and a
simulation with ``numpy.random.default_rng``.
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np
import pytest

from goeformal.chains import MarkovSource, paper_chain, random_ergodic
from goeformal.scheduling import (
    DEFAULT_TOL,
    SchedulingProblem,
    TimingPolicy,
    best_periodic,
    brute_force_timing,
    evaluate_timing,
    optimal_timing,
    policy_iteration,
    policy_metrics,
    pull_pattern,
    solve_mpi,
)

# --------------------------------------------------------------------------- references


def own_powers(P: np.ndarray, T: int) -> np.ndarray:
    out = [np.eye(P.shape[0])]
    for _ in range(T):
        out.append(out[-1] @ P)
    return np.array(out)


def own_map_reward(P: np.ndarray, T: int) -> np.ndarray:
    """m[s, Δ-1] = max_j (P^Δ)[s, j] for Δ = 1..T."""
    return own_powers(P, T)[1:].max(axis=2).T


def own_value_table(P, beta, gamma, T, sigma) -> np.ndarray:
    """Value V(s, Δ) of the timing policy, by a dense solve on the (s, Δ) chain.

    Wait (reward m(s, Δ), go to (s, Δ + 1)) for Δ < σ(s); pull (reward 1 - β, go to
    (s', 1) with s' ~ row s of P^Δ) for Δ >= σ(s).
    """
    n = P.shape[0]
    pw = own_powers(P, T)
    m = own_map_reward(P, T)
    N = n * T
    Pi = np.zeros((N, N))
    r = np.zeros(N)
    for s in range(n):
        for d in range(1, T + 1):
            i = s * T + d - 1
            if d < sigma[s]:
                r[i] = m[s, d - 1]
                Pi[i, i + 1] = 1.0
            else:
                r[i] = 1.0 - beta
                Pi[i, np.arange(n) * T] = pw[d, s]
    return np.linalg.solve(np.eye(N) - gamma * Pi, r).reshape(n, T)


def own_W(P, beta, gamma, T, sigma) -> np.ndarray:
    return own_value_table(P, beta, gamma, T, sigma)[:, 0]


def own_bellman(P, beta, gamma, T, V) -> np.ndarray:
    """Optimal Bellman operator on (s, Δ), written from the model description."""
    n = P.shape[0]
    pw = own_powers(P, T)
    m = own_map_reward(P, T)
    TV = np.empty((n, T))
    for s in range(n):
        for d in range(1, T + 1):
            pull = 1.0 - beta + gamma * pw[d, s] @ V[:, 0]
            TV[s, d - 1] = pull if d == T else max(pull, m[s, d - 1] + gamma * V[s, d])
    return TV


def enumerate_timing(P, beta, gamma, T):
    """All T^n timing policies with their exact W, sorted by sum(W) descending."""
    n = P.shape[0]
    out = [
        (own_W(P, beta, gamma, T, np.array(sig)), np.array(sig))
        for sig in itertools.product(range(1, T + 1), repeat=n)
    ]
    out.sort(key=lambda x: -x[0].sum())
    return out


def random_problem(seed: int):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 5))
    T = int(rng.integers(2, 5))
    beta = float(rng.uniform(0.0, 2.0))
    gamma = float(rng.uniform(0.5, 0.95))
    P = random_ergodic(n, seed=1000 + seed)
    return SchedulingProblem(MarkovSource(P), beta=beta, gamma=gamma, t_max=T), P


N_RANDOM = 60

# --------------------------------------------------------------------------- validation


@pytest.fixture
def src2():
    return MarkovSource([[0.9, 0.1], [0.4, 0.6]])


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"beta": -0.1}, r"^beta must be >= 0"),
        ({"beta": float("nan")}, r"^beta must be finite"),
        ({"beta": float("inf")}, r"^beta must be finite"),
        ({"beta": "1"}, r"^beta must be a real number"),
        ({"gamma": 1.0}, r"^gamma must be < 1"),
        ({"gamma": 1.5}, r"^gamma must be < 1"),
        ({"gamma": -0.1}, r"^gamma must be >= 0"),
        ({"gamma": float("nan")}, r"^gamma must be finite"),
        ({"t_max": 0}, r"^t_max must be >= 1"),
        ({"t_max": -3}, r"^t_max must be >= 1"),
        ({"t_max": 2.5}, r"^t_max must be an integer"),
        ({"t_max": 3.0}, r"^t_max must be an integer"),
        ({"t_max": True}, r"^t_max must be an integer"),
    ],
)
def test_problem_validation(src2, kwargs, pattern):
    args = {"beta": 1.0, "gamma": 0.9, "t_max": 4, **kwargs}
    with pytest.raises(ValueError, match=pattern):
        SchedulingProblem(src2, **args)


def test_problem_needs_markov_source():
    with pytest.raises(ValueError, match=r"^source must be a MarkovSource"):
        SchedulingProblem([[1.0]], beta=1.0)


@pytest.mark.parametrize(
    ("sigma", "t_max", "pattern"),
    [
        ([0, 1], 3, r"^sigma values must lie in 1\.\.t_max=3"),
        ([1, 4], 3, r"^sigma values must lie in 1\.\.t_max=3, found 4"),
        ([-1, 2], 3, r"^sigma values must lie"),
        ([1.5, 2.0], 3, r"^sigma must hold integers"),
        ([np.nan, 2.0], 3, r"^sigma must hold integers"),
        (["a", "b"], 3, r"^sigma must hold integers"),
        ([], 3, r"^sigma must be a non-empty 1-D"),
        ([[1, 2]], 3, r"^sigma must be a non-empty 1-D"),
        ([1, 2], 0, r"^t_max must be >= 1"),
        ([1, 2], 2.5, r"^t_max must be an integer"),
    ],
)
def test_timing_policy_validation(sigma, t_max, pattern):
    with pytest.raises(ValueError, match=pattern):
        TimingPolicy(np.asarray(sigma) if sigma != [] else np.array([], dtype=int), t_max)


def test_timing_policy_accepts_integral_floats_and_is_hashable():
    a = TimingPolicy(np.array([1.0, 3.0]), 3)
    b = TimingPolicy([1, 3], 3)
    assert a.sigma.dtype == np.int64 and a == b and hash(a) == hash(b)
    assert not a.is_periodic and TimingPolicy.periodic(2, 3, 4).is_periodic
    assert a != TimingPolicy([1, 3], 4)
    with pytest.raises(ValueError):
        a.sigma[0] = 2  # read-only
    with pytest.raises(ValueError, match=r"^period must be <= 4"):
        TimingPolicy.periodic(5, 3, 4)


def test_policy_checked_against_problem(src2):
    pr = SchedulingProblem(src2, beta=1.0, gamma=0.9, t_max=3)
    with pytest.raises(ValueError, match=r"policy has 3 states but the chain has 2"):
        evaluate_timing(pr, TimingPolicy([1, 2, 3], 3))
    with pytest.raises(ValueError, match=r"policy values must lie in 1\.\.t_max=3"):
        policy_metrics(pr, TimingPolicy([1, 4], 4))
    with pytest.raises(ValueError, match=r"^policy must be a TimingPolicy"):
        evaluate_timing(pr, np.array([1, 2]))
    with pytest.raises(ValueError, match=r"^pull must have shape \(2, 3\)"):
        pr.evaluate(np.zeros((2, 4), dtype=bool))


def test_solver_argument_validation(src2):
    pr = SchedulingProblem(src2, beta=1.0, gamma=0.9, t_max=3)
    with pytest.raises(ValueError, match=r"^tol must be > 0"):
        solve_mpi(pr, tol=0.0)
    with pytest.raises(ValueError, match=r"^m must be >= 0"):
        solve_mpi(pr, m=-1)
    with pytest.raises(ValueError, match=r"^max_iter must be >= 1"):
        solve_mpi(pr, max_iter=0)
    big = SchedulingProblem(MarkovSource(random_ergodic(6, seed=0)), beta=1.0, gamma=0.9, t_max=10)
    with pytest.raises(ValueError, match=r"10\^6 = 1000000 evaluations > limit=200000"):
        brute_force_timing(big)


# --------------------------------------------------------------------------- exact evaluation


def test_map_reward_and_estimate_match_matrix_powers():
    P = random_ergodic(4, seed=7)
    pr = SchedulingProblem(MarkovSource(P), beta=0.5, gamma=0.9, t_max=5)
    pw = own_powers(P, 5)
    np.testing.assert_allclose(pr.map_reward, own_map_reward(P, 5), rtol=0, atol=1e-15)
    for s in range(4):
        for d in range(6):
            row = pw[d, s]
            assert pr.map_estimate[s, d] == np.flatnonzero(row >= row.max() - 1e-15)[0]


@pytest.mark.parametrize("k", [1, 2, 3, 5])
@pytest.mark.parametrize("beta", [0.0, 0.4, 1.7])
def test_one_state_chain_closed_form(k, beta):
    # P = [[1]]: m = 1 always. W = [(1 - g^(k-1)) / (1 - g) + g^(k-1)(1 - beta)] / (1 - g^k)
    g, T = 0.8, 5
    pr = SchedulingProblem(MarkovSource([[1.0]]), beta=beta, gamma=g, t_max=T)
    W = evaluate_timing(pr, TimingPolicy([k], T))
    expected = ((1 - g ** (k - 1)) / (1 - g) + g ** (k - 1) * (1 - beta)) / (1 - g**k)
    assert W[0] == pytest.approx(expected, abs=1e-12)
    if beta > 0:  # waiting is strictly better than paying for a pull
        for res in (solve_mpi(pr), policy_iteration(pr)):
            assert res.sigma.tolist() == [T]


@pytest.mark.parametrize("seed", range(25))
def test_evaluate_timing_agrees_with_decision_table(seed):
    pr, P = random_problem(seed)
    rng = np.random.default_rng(10_000 + seed)
    n, T = pr.n_states, pr.t_max
    sigma = rng.integers(1, T + 1, size=n)
    pol = TimingPolicy(sigma, T)
    table = np.zeros((n, T), dtype=bool)
    table[np.arange(n), sigma - 1] = True  # pull at Δ = σ(s)
    W = evaluate_timing(pr, pol)
    V = pr.evaluate(table)
    np.testing.assert_allclose(W, V[:, 0], rtol=0, atol=1e-10)
    # decisions at Δ > σ(s) are never reached from (s, 1): W does not depend on them
    table2 = table | (rng.random((n, T)) < 0.5) & (np.arange(1, T + 1) > sigma[:, None])
    np.testing.assert_allclose(pr.evaluate(table2)[:, 0], W, rtol=0, atol=1e-10)
    # independent dense solve on the (s, Δ) chain
    ref = own_value_table(P, pr.beta, pr.gamma, T, sigma)
    np.testing.assert_allclose(W, ref[:, 0], rtol=0, atol=1e-10)
    reached = np.arange(1, T + 1) <= sigma[:, None]  # (s, Δ) visited from (s, 1)
    np.testing.assert_allclose(V[reached], ref[reached], rtol=0, atol=1e-10)
    # evaluated values are a fixed point of the policy's Bellman operator, which (like
    # evaluate) forces the pull at Δ = t_max whatever the table says there
    np.testing.assert_allclose(pr.apply_policy(V, table), V, rtol=0, atol=1e-10)
    forced = table.copy()
    forced[:, -1] = True
    np.testing.assert_array_equal(pr.apply_policy(V, forced), pr.apply_policy(V, table))
    np.testing.assert_array_equal(pr.evaluate(forced), pr.evaluate(table))


# --------------------------------------------------------------------------- solvers


@functools.cache
def random_case(seed: int):
    pr, P = random_problem(seed)
    ranked = enumerate_timing(P, pr.beta, pr.gamma, pr.t_max)
    gap = float(ranked[0][0].sum() - ranked[1][0].sum())
    return pr, P, ranked[0][0], ranked[0][1], gap


@pytest.mark.parametrize("seed", range(N_RANDOM))
def test_mpi_pi_bruteforce_agree(seed):
    pr, P, W_best, sig_best, gap = random_case(seed)
    mpi = solve_mpi(pr)
    pi = policy_iteration(pr)
    bf = brute_force_timing(pr)
    assert mpi.success and pi.success
    for pol in (mpi.policy, pi.policy, bf):
        W = evaluate_timing(pr, pol)
        np.testing.assert_allclose(W, W_best, rtol=0, atol=1e-8)
        np.testing.assert_allclose(
            own_W(P, pr.beta, pr.gamma, pr.t_max, pol.sigma), W_best, rtol=0, atol=1e-8
        )
        # the optimal timing policy dominates in every state: no policy beats it anywhere
        assert np.all(W >= W_best - 1e-8)
    if gap > 1e-7:  # unique optimum
        for pol in (mpi.policy, pi.policy, bf):
            np.testing.assert_array_equal(pol.sigma, sig_best)
    # the decision table and its timing policy are consistent
    for res in (mpi, pi):
        pull = res.pull.copy()
        pull[:, -1] = True
        assert res.sigma.tolist() == [int(np.argmax(row)) + 1 for row in pull]


def test_random_optima_mostly_unique():
    """Guard: the sigma-equality branch above is exercised on most cases."""
    unique = sum(random_case(seed)[4] > 1e-7 for seed in range(N_RANDOM))
    assert unique >= N_RANDOM // 2


def test_random_optima_not_trivial():
    """Guard: the random cases are not all 'always pull' or 'never pull'."""
    kinds = set()
    for seed in range(N_RANDOM):
        pr, _, _, sig, _ = random_case(seed)
        kinds.add("pull1" if np.all(sig == 1) else "tmax" if np.all(sig == pr.t_max) else "mix")
    assert kinds == {"pull1", "tmax", "mix"}


@pytest.mark.parametrize("seed", range(0, N_RANDOM, 3))
@pytest.mark.parametrize("tol", [1e-10, 1e-6, 1e-3])
def test_mpi_bellman_residual_bound(seed, tol):
    pr, P, *_ = random_case(seed)
    g = pr.gamma
    res = solve_mpi(pr, tol=tol)
    assert res.success
    V = res.values
    own_res = float(np.abs(own_bellman(P, pr.beta, g, pr.t_max, V) - V).max())
    assert res.bellman_residual == pytest.approx(own_res, abs=1e-12)
    # span stopping rule + MacQueen bounds: ||V - V*|| < tol / 2, hence
    # ||T V - V|| <= (1 + γ) ||V - V*|| < (1 + γ) tol / 2. Slack: round-off on O(1/(1-γ)).
    slack = 1e-12 / (1 - g)
    assert own_res <= (1 + g) * tol / 2 + slack
    V_star = policy_iteration(pr).values
    assert np.abs(V - V_star).max() <= tol / 2 + slack
    # the greedy policy is tol-optimal
    W = evaluate_timing(pr, res.policy)
    assert np.all(W >= V_star[:, 0] - tol - slack)


@pytest.mark.parametrize("seed", range(0, N_RANDOM, 4))
def test_bellman_residual_detects_perturbation(seed):
    """The residual certificate is meaningful: moving one entry of V* by δ raises the
    residual to at least (1 - γ) δ (T is monotone and a γ-contraction)."""
    pr, P, *_ = random_case(seed)
    V = solve_mpi(pr).values
    rng = np.random.default_rng(seed)
    for _ in range(3):
        delta = 1e-3
        Vp = V.copy()
        idx = (int(rng.integers(pr.n_states)), int(rng.integers(pr.t_max)))
        Vp[idx] += delta
        lower = (1 - pr.gamma) * delta - 1e-10
        assert pr.bellman_residual(Vp) >= lower
        assert np.abs(own_bellman(P, pr.beta, pr.gamma, pr.t_max, Vp) - Vp).max() >= lower
    assert pr.bellman_residual(V) < 1e-9


def test_mpi_not_converged_flag():
    pr = SchedulingProblem(paper_chain(12, 4), beta=0.8, gamma=0.9, t_max=6)
    res = solve_mpi(pr, max_iter=1, m=0)
    assert not res.success and res.iterations == 1 and res.message == "max_iter=1 reached"
    assert res.tolerance == math.inf
    assert res.bellman_residual > 1e-3  # one value-iteration sweep is far from V*
    full = solve_mpi(pr)
    assert full.success and full.message == "span stopping rule met"
    assert full.tolerance == 1e-10


@pytest.mark.parametrize("m", [0, 1, 5, 50])
def test_mpi_independent_of_sweeps(m):
    pr = SchedulingProblem(paper_chain(12, 4), beta=0.8, gamma=0.9, t_max=6)
    ref = policy_iteration(pr)
    res = solve_mpi(pr, m=m)
    assert res.success
    np.testing.assert_allclose(res.values, ref.values, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(res.sigma, ref.sigma)


def test_gamma_zero_is_myopic():
    P = random_ergodic(4, seed=11)
    beta, T = 0.35, 4
    pr = SchedulingProblem(MarkovSource(P), beta=beta, gamma=0.0, t_max=T)
    res = solve_mpi(pr)
    m = own_map_reward(P, T)
    expected = np.maximum(m, 1 - beta)
    expected[:, -1] = 1 - beta
    np.testing.assert_allclose(res.values, expected, rtol=0, atol=1e-15)
    sig = [next(d for d in range(1, T + 1) if d == T or 1 - beta > m[s, d - 1]) for s in range(4)]
    assert res.sigma.tolist() == sig


def test_deterministic_cycle_never_pulls():
    P = np.roll(np.eye(5), 1, axis=1)
    pr = SchedulingProblem(MarkovSource(P), beta=0.1, gamma=0.95, t_max=7)
    for res in (solve_mpi(pr), policy_iteration(pr)):
        assert res.sigma.tolist() == [7] * 5
    met = policy_metrics(pr, TimingPolicy([7] * 5, 7))
    assert met.bob_accuracy == pytest.approx(1.0, abs=1e-14)
    assert met.transmission_rate == pytest.approx(1 / 7, abs=1e-14)
    assert met.average_reward == pytest.approx((6 + 0.9) / 7, abs=1e-14)


def test_discounted_value_definition():
    pr, P, *_ = random_case(5)
    res = solve_mpi(pr)
    mu0 = np.asarray(pr.source.mu0)
    expected = 1 - pr.beta + pr.gamma * mu0 @ own_W(P, pr.beta, pr.gamma, pr.t_max, res.sigma)
    assert pr.discounted_value(res.values) == pytest.approx(expected, abs=1e-9)
    assert policy_metrics(pr, res.policy).discounted_value == pytest.approx(expected, abs=1e-10)


# --------------------------------------------------------------------------- metrics vs MC


def simulate(P, mu0, beta, T, sigma, rng, *, replicas=4000, burn=210, steps=840):
    """Vectorised simulation of Bob's timing policy over independent replicas.

    Step 0: Bob pulls s(0) ~ mu0. Each later step the true state moves by P; with Δ the
    steps since the last received state ``last``, Bob pulls when Δ = σ(last) (reward
    1 - β, estimate correct) and otherwise guesses argmax_j (P^Δ)[last, j] (reward 1 if
    right). Returns per-replica time averages over ``steps`` steps after ``burn``.
    ``steps`` = 840 is a multiple of every period <= 8, so a periodic policy (which
    never forgets its phase) is averaged over whole periods.
    """
    n = P.shape[0]
    cum = np.cumsum(P, axis=1)
    pw = own_powers(P, T)
    est = pw.argmax(axis=2).T  # est[s, Δ]
    s = rng.choice(n, size=replicas, p=mu0)
    last = s.copy()
    delta = np.zeros(replicas, dtype=np.int64)
    pulls = np.zeros(replicas)
    reward = np.zeros(replicas)
    correct = np.zeros(replicas)
    for t in range(burn + steps):
        u = rng.random(replicas)
        s = np.minimum((cum[s] < u[:, None]).sum(axis=1), n - 1)
        delta += 1
        pull = delta == sigma[last]
        right = s == est[last, np.minimum(delta, T)]
        if t >= burn:
            pulls += pull
            reward += np.where(pull, 1.0 - beta, right)
            correct += pull | right
        last = np.where(pull, s, last)
        delta = np.where(pull, 0, delta)
    return pulls / steps, reward / steps, correct / steps


def assert_within_5se(samples: np.ndarray, exact: float):
    mean = float(samples.mean())
    se = float(samples.std(ddof=1)) / math.sqrt(samples.size)
    assert abs(mean - exact) <= 5 * se + 1e-12, (mean, exact, se)


@pytest.mark.parametrize(
    ("case", "seed"),
    [("random", 0), ("random", 1), ("random", 2), ("periodic", 3), ("paper-mpi", 4)],
)
def test_policy_metrics_match_monte_carlo(case, seed):
    rng = np.random.default_rng(seed)
    if case == "paper-mpi":
        src = paper_chain(12, 2)
        beta, T = 0.9, 6
        pr = SchedulingProblem(src, beta=beta, gamma=0.95, t_max=T)
        pol = solve_mpi(pr).policy
        assert not pol.is_periodic
    else:
        n, T, beta = 4, 4, 0.7
        src = MarkovSource(random_ergodic(n, seed=rng, density=1.0))
        pr = SchedulingProblem(src, beta=beta, gamma=0.9, t_max=T)
        if case == "periodic":
            pol = TimingPolicy.periodic(3, n, T)
        else:
            pol = TimingPolicy(np.array([1, 2, 3, 4])[rng.permutation(n)], T)
    met = policy_metrics(pr, pol)
    rate, rew, acc = simulate(
        np.asarray(src.P), np.asarray(src.mu0), beta, T, np.asarray(pol.sigma), rng
    )
    assert_within_5se(rate, met.transmission_rate)
    assert_within_5se(rew, met.average_reward)
    assert_within_5se(acc, met.bob_accuracy)
    # internal consistency: reward = accuracy - β · rate, per step
    assert met.average_reward == pytest.approx(
        met.bob_accuracy - beta * met.transmission_rate, abs=1e-12
    )


def test_policy_metrics_epoch_and_tau_law():
    rng = np.random.default_rng(21)
    P = random_ergodic(5, seed=rng, density=1.0)
    pr = SchedulingProblem(MarkovSource(P), beta=0.6, gamma=0.9, t_max=4)
    sigma = np.array([1, 2, 2, 4, 3])
    met = policy_metrics(pr, TimingPolicy(sigma, 4))
    pw = own_powers(P, 4)
    Q = np.array([pw[sigma[s], s] for s in range(5)])
    np.testing.assert_allclose(met.induced_chain, Q, rtol=0, atol=1e-15)
    w, v = np.linalg.eig(Q.T)
    nu = np.real(v[:, np.argmin(np.abs(w - 1))])
    nu /= nu.sum()
    np.testing.assert_allclose(met.epoch_law, nu, rtol=0, atol=1e-10)
    tau = np.array([nu[sigma == k].sum() for k in range(1, 5)])
    np.testing.assert_allclose(met.tau_law, tau, rtol=0, atol=1e-10)
    assert met.entropy_tau == pytest.approx(-sum(p * math.log2(p) for p in tau if p > 0), abs=1e-10)
    assert met.entropy_tau > 0
    assert met.transmission_rate == pytest.approx(1 / float(nu @ sigma), abs=1e-10)


@pytest.mark.parametrize("period", [1, 2, 3, 5])
def test_entropy_tau_zero_for_periodic(period):
    pr = SchedulingProblem(paper_chain(30, 8), beta=1.0, t_max=5)
    met = policy_metrics(pr, TimingPolicy.periodic(period, 30, 5))
    # exactly 0 in exact arithmetic; tau_law sums to 1 only up to round-off
    assert abs(met.entropy_tau) <= 1e-12
    expected_tau = np.zeros(5)
    expected_tau[period - 1] = 1.0
    np.testing.assert_allclose(met.tau_law, expected_tau, rtol=0, atol=1e-12)
    assert met.transmission_rate == pytest.approx(1 / period, abs=1e-12)


# --------------------------------------------------------------------------- paper grid

THETAS = [2**k for k in range(8)]  # 1, 2, 4, ..., 128
BETAS = [round(0.2 * k, 10) for k in range(1, 11)]  # 0.2, 0.4, ..., 2.0
GRID_N, GRID_T = 30, 10


@functools.cache
def grid_source(theta: int, reading: str) -> MarkovSource:
    return paper_chain(GRID_N, theta, theta_reading=reading)


def periodic_closed_forms(src: MarkovSource, beta: float, gamma: float, T: int):
    """Exact average reward and discounted value of periodic polling with periods 1..T,
    started from the stationary law mu (mu P^k = mu, so every epoch starts from mu):

    avg(k)  = (sum_{Δ<k} mu·m(Δ) + 1 - β) / k
    disc(k) = 1 - β + γ (sum_{Δ<k} γ^(Δ-1) mu·m(Δ) + γ^(k-1) (1 - β)) / (1 - γ^k)
    """
    mu = np.asarray(src.mu0)
    mbar = mu @ own_map_reward(np.asarray(src.P), T)  # mbar[Δ-1]
    avg, disc = [], []
    for k in range(1, T + 1):
        wait = mbar[: k - 1]
        avg.append((wait.sum() + 1 - beta) / k)
        w = (gamma ** np.arange(k - 1) @ wait + gamma ** (k - 1) * (1 - beta)) / (1 - gamma**k)
        disc.append(1 - beta + gamma * w)
    return np.array(avg), np.array(disc)


@functools.cache
def grid_case(theta: int, beta: float, reading: str):
    src = grid_source(theta, reading)
    np.testing.assert_allclose(src.mu0, src.stationary, rtol=0, atol=0)
    pr = SchedulingProblem(src, beta=beta, t_max=GRID_T)
    res = solve_mpi(pr)
    assert res.success
    met = policy_metrics(pr, res.policy)
    pp_avg, pp_disc = periodic_closed_forms(src, beta, pr.gamma, GRID_T)
    return pr, res, met, pp_avg, pp_disc


GRID = [(th, b) for th in THETAS for b in BETAS]


@pytest.mark.parametrize("reading", ["printed", "inverse"])
def test_mpi_beats_periodic_discounted_on_paper_grid(reading):
    failures = []
    for theta, beta in GRID:
        _, _, met, _, pp_disc = grid_case(theta, beta, reading)
        if met.discounted_value < pp_disc.max() - 1e-9:
            failures.append((theta, beta, met.discounted_value - pp_disc.max()))
    assert not failures, failures


@pytest.mark.parametrize("reading", ["printed", "inverse"])
def test_mpi_beats_periodic_average_reward_on_paper_grid(reading):
    failures = []
    for theta, beta in GRID:
        _, _, met, pp_avg, _ = grid_case(theta, beta, reading)
        if met.average_reward < pp_avg.max() - 1e-9:
            failures.append((theta, beta, met.average_reward - pp_avg.max()))
    assert not failures, failures


@pytest.mark.parametrize("reading", ["printed", "inverse"])
def test_grid_is_not_trivial(reading):
    """Guard: on part of the grid MPI strictly beats every periodic policy, so the two
    comparisons above are not vacuous equalities."""
    strict = sum(
        grid_case(th, b, reading)[2].average_reward > grid_case(th, b, reading)[3].max() + 1e-6
        for th, b in GRID
    )
    assert strict >= 10


@pytest.mark.parametrize(
    ("theta", "beta", "reading"),
    [
        (1, 0.2, "printed"),
        (8, 1.0, "printed"),
        (128, 2.0, "printed"),
        (32, 1.4, "inverse"),
        (128, 0.6, "inverse"),
    ],
)
def test_best_periodic_and_metrics_match_closed_forms(theta, beta, reading):
    pr, res, _, pp_avg, pp_disc = grid_case(theta, beta, reading)
    pol, met = best_periodic(pr)
    assert pol.is_periodic
    best = int(np.flatnonzero(pp_avg >= pp_avg.max() - 1e-9)[0]) + 1  # ties: shorter period
    assert pol.sigma[0] == best
    assert met.average_reward == pytest.approx(pp_avg[best - 1], abs=1e-10)
    for k in (1, 4, GRID_T):
        m = policy_metrics(pr, TimingPolicy.periodic(k, GRID_N, GRID_T))
        assert m.average_reward == pytest.approx(pp_avg[k - 1], abs=1e-10)
        assert m.discounted_value == pytest.approx(pp_disc[k - 1], abs=1e-9)
    # the MPI result on the paper chain: residual certificate and exact-solver agreement
    assert res.bellman_residual < 1e-10
    ref = policy_iteration(pr)
    np.testing.assert_allclose(res.values, ref.values, rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", range(12))
def test_epoch_and_step_partial_evaluation_agree(seed):
    """Both partial evaluations of solve_mpi reach the same certified optimum."""
    rng = np.random.default_rng([77, seed])
    S, T = int(rng.integers(2, 6)), int(rng.integers(2, 6))
    src = MarkovSource(random_ergodic(S, rng))
    prob = SchedulingProblem(
        src, beta=float(rng.uniform(0, 2)), gamma=float(rng.uniform(0.5, 0.97)), t_max=T
    )
    a = solve_mpi(prob, evaluation="epoch")
    b = solve_mpi(prob, evaluation="step")
    exact = policy_iteration(prob).values
    for r in (a, b):
        assert r.success
        np.testing.assert_allclose(r.values, exact, rtol=0, atol=1e-8)
    np.testing.assert_allclose(prob.evaluate(a.pull), prob.evaluate(b.pull), rtol=0, atol=1e-8)


def test_solve_mpi_rejects_unknown_evaluation():
    prob = SchedulingProblem(MarkovSource([[0.5, 0.5], [0.5, 0.5]]), beta=0.5, gamma=0.9, t_max=2)
    with pytest.raises(ValueError, match="evaluation"):
        solve_mpi(prob, evaluation="sideways")


@pytest.mark.parametrize("gamma", [0.999, 0.9999])
@pytest.mark.parametrize("beta", [0.2, 1.0, 2.0])
def test_mpi_converges_when_tol_is_below_float_resolution(gamma, beta):
    # tol (1-γ)/γ = 1e-13 and 1e-14 lie below the rounding noise of V ~ 1/(1-γ): the span
    # rule alone never fires there. MPI must stop at the float64 floor, say so, and still
    # return the exact policy-iteration optimum.
    from goeformal.scheduling import SPAN_FLOOR_ULPS

    prob = SchedulingProblem(paper_chain(30, 32, theta_reading="inverse"), beta=beta, gamma=gamma)
    res = solve_mpi(prob)
    assert res.success, res.message
    assert res.tolerance > DEFAULT_TOL and "float64 floor" in res.message
    scale = float(np.abs(res.values).max())
    floor = SPAN_FLOOR_ULPS * np.finfo(float).eps * scale * 1.5 * gamma / (1 - gamma)
    assert res.tolerance <= floor
    assert np.array_equal(res.sigma, policy_iteration(prob).sigma)
    assert res.bellman_residual < res.tolerance


def test_optimal_timing_refuses_an_unconverged_mpi():
    prob = SchedulingProblem(paper_chain(30, 32, theta_reading="inverse"), beta=1.0, gamma=0.99)
    assert not solve_mpi(prob, max_iter=2).success
    with pytest.raises(RuntimeError, match=r"did not converge: max_iter=2 reached"):
        optimal_timing(prob, max_iter=2)
    assert np.array_equal(optimal_timing(prob).sigma, policy_iteration(prob).sigma)
    with pytest.raises(RuntimeError, match=r"policy_iteration did not converge: max_iter reached"):
        policy_iteration(prob, max_iter=1).require_converged()
    assert solve_mpi(prob).tolerance == DEFAULT_TOL


# --------------------------------------------------------------------------- result protocol


def test_results_compare_as_bool_and_are_read_only():
    pr = SchedulingProblem(paper_chain(12, 4), beta=0.8, gamma=0.9, t_max=6)
    a, b = solve_mpi(pr), solve_mpi(pr)
    assert (a == b) is True
    assert (a != b) is False
    assert (solve_mpi(pr, m=0) == a) is False  # other iteration count: a different record
    assert (policy_iteration(pr) == a) is False
    for arr in (a.values, a.pull, a.sigma):
        first = (0,) * arr.ndim
        with pytest.raises(ValueError, match="read-only"):
            arr[first] = arr[first]
        with pytest.raises(ValueError, match="read-only"):
            arr[...] = 0
    with pytest.raises(AttributeError):
        a.values = np.zeros_like(a.values)  # type: ignore[misc]  # frozen dataclass
    met = policy_metrics(pr, a.policy)
    assert (met == policy_metrics(pr, a.policy)) is True
    with pytest.raises(ValueError, match="read-only"):
        met.epoch_law[0] = 1.0
    with pytest.raises(TypeError):
        hash(a)  # results hold arrays: unhashable, like arrays
    assert a.success and a.status == "converged" and a.message == "span stopping rule met"


def test_matrix_powers_are_shared_and_read_only():
    src = MarkovSource(random_ergodic(3, seed=4))
    pw = src.matrix_powers(5)
    with pytest.raises(ValueError, match="read-only"):
        pw[1, 0, 0] = 0.0
    np.testing.assert_allclose(src.matrix_powers(8)[:6], pw, rtol=0, atol=0)
    np.testing.assert_allclose(src.matrix_powers(8), own_powers(np.asarray(src.P), 8),
                               rtol=0, atol=1e-15)


# --------------------------------------------------------------------------- signatures


def test_scheduling_problem_is_keyword_only_after_source(src2):
    with pytest.raises(TypeError):
        SchedulingProblem(src2, 1.0, 0.9, 10)  # type: ignore[misc]
    with pytest.raises(TypeError):
        SchedulingProblem(src2, 1.0)  # type: ignore[misc]
    with pytest.raises(TypeError):
        SchedulingProblem(src2)  # type: ignore[call-arg]  # beta has no default
    pr = SchedulingProblem(src2, beta=1.0, gamma=0.9, t_max=10)
    assert (pr.beta, pr.gamma, pr.t_max) == (1.0, 0.9, 10)


def _invalid_calls():
    from goeformal.chains import mixing_time, sample_path
    from goeformal.eavesdropping import EveModel, EveTracker, leakage_trace, smooth

    src = MarkovSource([[0.9, 0.1], [0.4, 0.6]])
    pol = TimingPolicy([1, 2], 2)
    model = EveModel(src, pol)
    pr = SchedulingProblem(src, beta=1.0, t_max=2)
    return [
        ("beta", lambda: SchedulingProblem(src, beta=-1.0)),
        ("gamma", lambda: SchedulingProblem(src, beta=1.0, gamma=1.0)),
        ("t_max", lambda: SchedulingProblem(src, beta=1.0, t_max=0)),
        ("source", lambda: SchedulingProblem([[1.0]], beta=1.0)),
        ("sigma", lambda: TimingPolicy([0, 1], 2)),
        ("period", lambda: TimingPolicy.periodic(3, 2, 2)),
        ("tol", lambda: solve_mpi(pr, tol=0.0)),
        ("evaluation", lambda: solve_mpi(pr, evaluation="sideways")),
        ("policy", lambda: evaluate_timing(pr, TimingPolicy([1, 2, 1], 2))),
        ("states", lambda: pull_pattern([0, 5], pol)),
        ("P", lambda: MarkovSource([[0.5, 0.4], [0.5, 0.5]])),
        ("mu0", lambda: MarkovSource([[0.5, 0.5], [0.5, 0.5]], [0.5, 0.6])),
        ("theta_reading", lambda: paper_chain(30, 2.0, theta_reading="inverted")),
        ("threshold", lambda: mixing_time(src.P, threshold=0.0)),
        ("n_steps", lambda: sample_path(src, 0, np.random.default_rng(0))),
        ("D", lambda: EveTracker(model, -1)),
        ("smoother", lambda: smooth(model, [1, 1], smoother="magic")),
        ("pulls", lambda: leakage_trace(model, [0, 1], 1)),
        ("pulls", lambda: smooth(model, [1, 1, 1, 1, 0, 0, 0])),  # impossible pattern
    ]


@pytest.mark.parametrize("index", range(19))
def test_invalid_argument_names_the_parameter(index):
    from goeformal.errors import InvalidArgument

    name, call = _invalid_calls()[index]
    with pytest.raises(InvalidArgument) as exc:
        call()
    assert exc.value.argument == name
    assert isinstance(exc.value, ValueError)
    assert name in str(exc.value)


def test_invalid_call_table_is_complete():
    assert len(_invalid_calls()) == 19


# --------------------------------------------------------------------------- best periodic


def _own_periodic_average(P: np.ndarray, mu: np.ndarray, beta: float, T: int) -> np.ndarray:
    """avg(k) = (1 - β + sum_{Δ<k} μ·m(Δ)) / k, from own matrix powers (μ0 = μ)."""
    mbar = mu @ own_map_reward(P, T)
    return np.array([(1.0 - beta + mbar[: k - 1].sum()) / k for k in range(1, T + 1)])


@pytest.mark.parametrize("seed", range(6))
def test_best_periodic_equals_per_period_exact_evaluation(seed):
    rng = np.random.default_rng([31, seed])
    src = MarkovSource(random_ergodic(3, rng))
    beta = float(rng.uniform(0.0, 2.0))
    T = 15
    pr = SchedulingProblem(src, beta=beta, t_max=T)
    pol, met = best_periodic(pr)
    per_period = [policy_metrics(pr, TimingPolicy.periodic(k, 3, T)).average_reward
                  for k in range(1, T + 1)]
    own = _own_periodic_average(np.asarray(src.P), np.asarray(src.stationary), beta, T)
    np.testing.assert_allclose(per_period, own, rtol=0, atol=1e-12)
    best = int(np.flatnonzero(own >= own.max() - 1e-9)[0]) + 1  # ties: shorter period
    assert pol == TimingPolicy.periodic(best, 3, T)
    assert met.average_reward == pytest.approx(own[best - 1], abs=1e-12)
    assert met == policy_metrics(pr, pol)


def test_best_periodic_is_incremental_on_a_huge_t_max():
    """t_max = 100000 on a 3-state ergodic chain finishes (one pass over the periods; a
    per-period evaluation would cost O(t_max^2)) and equals the exact per-period search.

    Why the search on 1..12 decides it: μ·m(Δ) is non-increasing in Δ
    (max_j P^(Δ+1)[s, j] <= (P m(Δ))(s)), so for k > K the average of period k is a mean of
    avg(K) and terms <= μ·m(K); once the best average exceeds μ·m(K), no period beyond K
    can beat it. K = 400 is checked here with own matrix powers."""
    P = np.array([[0.8, 0.15, 0.05], [0.1, 0.7, 0.2], [0.3, 0.2, 0.5]])
    src = MarkovSource(P)
    big = SchedulingProblem(src, beta=0.3, t_max=100_000)
    pol, met = best_periodic(big)
    small = SchedulingProblem(src, beta=0.3, t_max=12)
    per_period = [policy_metrics(small, TimingPolicy.periodic(k, 3, 12)).average_reward
                  for k in range(1, 13)]
    k_small = int(np.argmax(per_period)) + 1
    assert k_small < 12  # an interior optimum
    K = 400
    mu = np.asarray(src.stationary)
    own = _own_periodic_average(P, mu, 0.3, K)
    np.testing.assert_allclose(own[:12], per_period, rtol=0, atol=1e-12)
    assert own.max() == pytest.approx(max(per_period), abs=1e-12)  # periods 13..400 lose
    mbar = mu @ own_map_reward(P, K)
    assert np.all(np.diff(mbar) <= 1e-15)
    assert max(per_period) > mbar[-1] + 1e-6  # ...and so do periods 401..100000
    assert int(pol.sigma[0]) == k_small and pol.t_max == 100_000
    assert met.average_reward == pytest.approx(per_period[k_small - 1], abs=1e-12)


def test_best_periodic_refuses_a_huge_t_max_on_a_periodic_chain():
    from goeformal.chains import random_periodic
    from goeformal.errors import InvalidArgument
    from goeformal.scheduling import MAX_PERIODS_EVALUATED

    src = MarkovSource(random_periodic(4, 2, seed=3))
    assert src.period == 2
    pr = SchedulingProblem(src, beta=0.5, t_max=MAX_PERIODS_EVALUATED + 1)
    with pytest.raises(InvalidArgument, match=r"t_max must be <= MAX_PERIODS_EVALUATED") as exc:
        best_periodic(pr)
    assert exc.value.argument == "t_max"
    # at a small t_max it is the per-period exact evaluation
    small = SchedulingProblem(src, beta=0.5, t_max=6)
    pol, met = best_periodic(small)
    avgs = [policy_metrics(small, TimingPolicy.periodic(k, 4, 6)).average_reward
            for k in range(1, 7)]
    best = int(np.flatnonzero(np.array(avgs) >= max(avgs) - 1e-9)[0]) + 1
    assert int(pol.sigma[0]) == best
    assert met.average_reward == pytest.approx(avgs[best - 1], abs=1e-12)


# --------------------------------------------------------------------------- the stepper


def own_pull_loop(states, sigma) -> list[bool]:
    """Bob following σ, written as a plain loop: a pull at step 0, then the next pull
    σ(s) steps after each pull that received s."""
    out, next_pull = [], 0
    for t, s in enumerate(states):
        if t == next_pull:
            out.append(True)
            next_pull = t + int(sigma[s])
        else:
            out.append(False)
    return out


@pytest.mark.parametrize("seed", range(30))
def test_pull_pattern_equals_a_hand_written_loop(seed):
    from goeformal.countermeasures import BobController
    from goeformal.scheduling import follow

    rng = np.random.default_rng([41, seed])
    S, T = int(rng.integers(1, 7)), int(rng.integers(1, 9))
    pol = TimingPolicy(rng.integers(1, T + 1, size=S), T)
    x = rng.integers(0, S, size=int(rng.integers(1, 80)))  # any path, not only likely ones
    want = own_pull_loop(x, pol.sigma)
    got = pull_pattern(x, pol)
    assert got.dtype == bool and got.tolist() == want
    assert list(follow(x, lambda n, s: int(pol.sigma[s]))) == want
    bob = BobController(MarkovSource(np.full((S, S), 1.0 / S)), pol)
    assert list(bob.pulls(x)) == want
    assert [t for t, _, _ in bob.decisions] == [t for t, y in enumerate(want) if y]
