"""Verification of the sequence-form LP over Bob's history-dependent strategies (issue 13).

Oracles used (none calls the code under test, ``goeformal.game.sequence``):

* Bob's reduced pure history-dependent strategies, enumerated here: a choice of ``τ`` at
  every history the strategy itself reaches, the intervals that reach past the horizon
  merged into one; each one evaluated exactly by ``evaluate_history_dependent`` (its own
  depth-first enumeration of received-state histories, not the tree builder);
* the explicit matrix game over those strategies against Eve's guess rules (one guess per
  observation ``(t, o)``), solved by ``solve_matrix_game`` (Dantzig's LP, cvxpy), by
  nashpy's ``linear_program`` and by pygambit's ``lp_solve``;
* brute-force maximisation over the enumerated strategies (Bob's best response), Kuhn's
  theorem written out (behavioural strategy -> mixture over pure strategies), and the tree
  counted here (sequences, observations).

When the full guess-rule matrix is too large for pygambit, Eve's guesses that are weakly
dominated at an observation (never more often right, against every Bob strategy) are
removed: payoffs are additive over observations, so a rule using a dominated guess is a
dominated column and the value is unchanged (``test_dominance_reduction_keeps_the_value``
checks this on the full matrices).
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np
import pytest

from goeformal.chains import MarkovSource, random_ergodic
from goeformal.countermeasures import ADE, ade_chooser
from goeformal.errors import InvalidArgument
from goeformal.game import (
    HistoryEquilibrium,
    TimingGame,
    bob_tree,
    evaluate_history_dependent,
    history_best_response,
    history_guarantee,
    mixture_joint,
    solve_equilibrium,
    solve_matrix_game,
    solve_sequence_form,
)
from goeformal.scheduling import SchedulingProblem, schedule_baselines

TOL = 1e-7
N_ORACLE = 32  # random tiny games checked against the explicit LP
N_MIXED = 5  # of which the first N_MIXED are drawn until no pure strategy is optimal
MAX_STRATEGIES = 1500  # Bob's reduced pure strategies per oracle instance
MAX_GAMBIT_ENTRIES = 6000  # pygambit's float simplex is slow beyond this


# --------------------------------------------------------------------------- oracles


def _powers(game):
    P = np.asarray(game.source.P, dtype=float)
    return [np.linalg.matrix_power(P, k) for k in range(game.t_max + 1)]


def _actions(tk, game):
    """Bob's distinct intervals after a pull at ``tk``: the ones that pull again inside the
    horizon, and one (the shortest) for "no pull before the horizon"."""
    N, T = game.horizon, game.t_max
    out = [tau for tau in range(1, T + 1) if tk + tau <= N - 1]
    if tk + T >= N:
        out.append(N - tk)
    return out


def _roots(game):
    mu0 = np.asarray(game.source.mu0)
    return [((0,), (int(s),)) for s in range(game.n_states) if mu0[s] > 0]


def _children(game, powers, h, tau):
    times, states = h
    tk = times[-1]
    if tk + tau > game.horizon - 1:
        return []
    row = powers[tau][states[-1]]
    return [((*times, tk + tau), (*states, s2)) for s2 in range(game.n_states) if row[s2] > 0]


def _count_strategies(game, powers):
    @functools.cache
    def count(h):
        return sum(
            math.prod(count(c) for c in _children(game, powers, h, tau))
            for tau in _actions(h[0][-1], game)
        )

    return math.prod(count(h) for h in _roots(game))


def _count_sequences(game, powers):
    """Bob's sequences ``(h, τ)`` over every history some strategy reaches."""
    n, stack = 0, _roots(game)
    while stack:
        h = stack.pop()
        for tau in _actions(h[0][-1], game):
            n += 1
            stack.extend(_children(game, powers, h, tau))
    return n


def _strategies(game, powers):
    """Every reduced pure strategy, as ``{history: τ}`` over the histories it reaches."""

    def sub(h):
        out = []
        for tau in _actions(h[0][-1], game):
            for combo in itertools.product(*(sub(c) for c in _children(game, powers, h, tau))):
                d = {h: tau}
                for part in combo:
                    d.update(part)
                out.append(d)
        return out

    out = []
    for combo in itertools.product(*(sub(h) for h in _roots(game))):
        d = {}
        for part in combo:
            d.update(part)
        out.append(d)
    return out


def _chooser(strategy):
    return lambda times, states: strategy[(tuple(times), tuple(states))]


def _tables(game, strategies):
    """``(R (B,), J (B, K, S), observations)``: each strategy's exact reward and Eve joint,
    from ``evaluate_history_dependent``; observations = every (t, o) some strategy reaches."""
    evs = [evaluate_history_dependent(game, _chooser(d)) for d in strategies]
    obs = sorted({(t, o) for ev in evs for t, pats in enumerate(ev.patterns) for o in pats})
    index = {k: i for i, k in enumerate(obs)}
    J = np.zeros((len(evs), len(obs), game.n_states))
    for b, ev in enumerate(evs):
        for t, pats in enumerate(ev.patterns):
            for k, o in enumerate(pats):
                J[b, index[(t, o)]] = ev.joint[t][k]
    R = np.array([ev.reward for ev in evs])
    G = np.array([ev.guaranteed_payoff for ev in evs])
    return R, J, obs, G


def _undominated(J):
    """Per observation, Eve's guesses not weakly dominated (ties: keep the lowest state)."""
    _, K, S = J.shape
    keep = []
    for k in range(K):
        col = J[:, k, :]
        keep.append([
            s for s in range(S)
            if not any(
                np.all(col[:, s2] >= col[:, s]) and (np.any(col[:, s2] > col[:, s]) or s2 < s)
                for s2 in range(S) if s2 != s
            )
        ])
    return keep


def _n_columns(guesses):
    return math.prod(len(g) for g in guesses)


def _payoff_matrix(game, R, J, guesses):
    """``M[b, g] = R_b − ε Σ_k J_b[k, g_k]`` over the rules ``g ∈ Π_k guesses[k]``."""
    rules = np.array(list(itertools.product(*guesses)), dtype=np.int64).reshape(-1, len(guesses))
    M = np.repeat(R[:, None], len(rules), axis=1)
    for k in range(len(guesses)):
        M -= game.epsilon * J[:, k, rules[:, k]]
    return M


def _random_game(rng, *, S=None, N=None, T=None, D=None):
    S = int(rng.integers(2, 4)) if S is None else S
    N = int(rng.integers(3, 6)) if N is None else N
    T = int(rng.integers(2, 4)) if T is None else T
    D = int(rng.integers(0, 3)) if D is None else D
    P = random_ergodic(S, rng, density=float(rng.choice([0.4, 0.7, 1.0])))
    mu0 = rng.dirichlet(np.ones(S))
    if rng.random() < 0.25:  # a state of zero initial probability (fewer roots)
        mu0[int(rng.integers(S))] = 0.0
        mu0 /= mu0.sum()
    return TimingGame(MarkovSource(P, mu0), horizon=N, D=D, beta=float(rng.uniform(0.0, 0.8)),
                      epsilon=float(rng.uniform(0.1, 1.2)), t_max=T)


@functools.cache
def _oracle_instance(i):
    """Oracle instance ``i``: a random tiny game, drawn (deterministically) until Bob's
    strategies are few, Eve's matrix fits pygambit and is not trivial (two columns or more)
    and, for ``i < N_MIXED``, no pure strategy is optimal."""
    rng = np.random.default_rng([2027, 13, i])
    for _ in range(500):
        game = _random_game(rng)
        powers = _powers(game)
        if _count_strategies(game, powers) > MAX_STRATEGIES:
            continue
        strategies = _strategies(game, powers)
        R, J, obs, G = _tables(game, strategies)
        S, K = game.n_states, len(obs)
        guesses = [list(range(S))] * K
        if len(strategies) * S**K > MAX_GAMBIT_ENTRIES:
            guesses = _undominated(J)
        n_cols = _n_columns(guesses)
        if n_cols < 2 or len(strategies) * n_cols > MAX_GAMBIT_ENTRIES:
            continue
        M = _payoff_matrix(game, R, J, guesses)
        sol = solve_matrix_game(M)
        assert sol.success
        pure = float(M.min(axis=1).max())
        if i < N_MIXED and sol.value < pure + 1e-5:
            continue
        return {"game": game, "strategies": strategies, "R": R, "J": J, "obs": obs, "G": G,
                "M": M, "value": sol.value, "pure": pure}
    raise AssertionError(f"no acceptable oracle instance for index {i}")


def _plan(tree, strategy):
    """The realization plan of a pure strategy on the tree (by history and interval)."""
    plan = np.zeros(tree.n_sequences)
    for j in range(tree.n_sequences):
        h = tree.histories[tree.seq_infoset[j]]
        if strategy.get(h) == tree.seq_tau[j]:
            plan[j] = 1.0
    return plan


def _pygambit_interval(M):
    """pygambit's float lp_solve: (its value, the interval [lo, hi] its strategies certify
    exactly: lo = row strategy's guarantee, hi = column strategy's)."""
    import pygambit

    g = pygambit.Game.from_arrays(M, -M)
    eq = pygambit.nash.lp_solve(g, rational=False).equilibria[0]
    bob, eve = list(g.players)
    x = np.array([float(eq[s]) for s in bob.strategies])
    y = np.array([float(eq[s]) for s in eve.strategies])
    x, y = x / x.sum(), y / y.sum()
    return float(eq.payoff(bob)), float((x @ M).min()), float((M @ y).max())


# --------------------------------------------------------------------------- 1. explicit LP


@pytest.mark.peers
@pytest.mark.parametrize("i", range(N_ORACLE))
def test_sequence_form_equals_the_explicit_lp_over_every_pure_history_strategy(i):
    import nashpy

    inst = _oracle_instance(i)
    game, M, v = inst["game"], inst["M"], inst["value"]
    eq = solve_equilibrium(game, bob="history")
    assert isinstance(eq, HistoryEquilibrium)
    assert eq.success, eq.certificate
    assert eq.value == pytest.approx(v, abs=TOL)
    # the same matrix by two peer libraries
    row, col = nashpy.Game(M).linear_program()
    assert float(row @ M @ col) == pytest.approx(v, abs=TOL)
    v_gambit, lo, hi = _pygambit_interval(M)
    assert lo - 1e-9 <= eq.value <= hi + 1e-9
    assert hi - lo <= 1e-5 and v_gambit == pytest.approx(v, abs=1e-5)
    # a pure strategy's guarantee never exceeds the value; the mixed instances need mixing
    assert inst["G"].max() == pytest.approx(inst["pure"], abs=1e-9)
    assert inst["pure"] <= eq.value + TOL
    if i < N_MIXED:
        assert eq.value > inst["pure"] + 1e-5
        assert eq.bob_support(), "a strictly mixed optimum must randomise somewhere"
    # the tree reaches exactly the observations the strategies reach
    assert sorted(eq.tree.observations) == inst["obs"]
    # column generation over pure strategies solves the same LP
    gen = solve_sequence_form(game, generation=True)
    assert gen.success, gen.certificate
    assert gen.value == pytest.approx(v, abs=TOL)
    assert history_guarantee(gen.tree, gen.plan) == pytest.approx(v, abs=TOL)


@pytest.mark.parametrize("i", range(N_ORACLE))
def test_behavioural_strategy_is_realised_by_a_mixture_of_pure_strategies(i):
    # Kuhn's theorem written out: weight of a pure strategy = product of the behavioural
    # probabilities of its choices; the mixture's guarantee, from the enumerated joints,
    # must be the value, and its realization plan the returned one.
    inst = _oracle_instance(i)
    game = inst["game"]
    eq = solve_sequence_form(game)
    beh = eq.behavioural(atol=0.0)
    for law in beh.values():
        assert sum(law.values()) == pytest.approx(1.0, abs=1e-9)
        assert all(p >= 0 for p in law.values())
    w = np.array([
        math.prod(beh.get(h, {}).get(tau, 0.0) for h, tau in d.items())
        for d in inst["strategies"]
    ])
    assert w.sum() == pytest.approx(1.0, abs=1e-8)
    J = np.einsum("b,bks->ks", w, inst["J"])
    guarantee = float(w @ inst["R"] - game.epsilon * J.max(axis=1).sum())
    assert guarantee == pytest.approx(eq.value, abs=1e-7)
    plan = sum(wb * _plan(eq.tree, d) for wb, d in zip(w, inst["strategies"], strict=True))
    np.testing.assert_allclose(plan, eq.plan, atol=1e-8)


def test_dominance_reduction_keeps_the_value():
    # the oracle's reduction of Eve's guesses, checked on full guess-rule matrices
    rng = np.random.default_rng([2027, 13, 1000])
    checked = 0
    while checked < 4:
        game = _random_game(rng, N=3)
        powers = _powers(game)
        if _count_strategies(game, powers) > 400:
            continue
        strategies = _strategies(game, powers)
        R, J, obs, _ = _tables(game, strategies)
        S, K = game.n_states, len(obs)
        reduced = _undominated(J)
        if len(strategies) * S**K > 300_000 or _n_columns(reduced) == S**K:
            continue
        full = solve_matrix_game(_payoff_matrix(game, R, J, [list(range(S))] * K)).value
        red = solve_matrix_game(_payoff_matrix(game, R, J, reduced)).value
        assert red == pytest.approx(full, abs=TOL)
        assert solve_sequence_form(game).value == pytest.approx(full, abs=TOL)
        checked += 1


@pytest.mark.peers
@pytest.mark.slow
def test_horizon_five_against_the_explicit_lp():
    # N = 5: Eve's guess rules are too many for pygambit, so only solve_matrix_game and
    # nashpy on the (dominance-reduced) matrix, up to ~1e6 entries
    import nashpy

    rng = np.random.default_rng([2027, 13, 5])
    checked = 0
    for _ in range(200):
        game = _random_game(rng, S=2, N=5, T=2)
        powers = _powers(game)
        if _count_strategies(game, powers) > 400:
            continue
        strategies = _strategies(game, powers)
        R, J, _, G = _tables(game, strategies)
        guesses = _undominated(J)
        if not 2 <= _n_columns(guesses) <= 1_000_000 // len(strategies):
            continue
        M = _payoff_matrix(game, R, J, guesses)
        v = solve_matrix_game(M).value
        row, col = nashpy.Game(M).linear_program()
        eq = solve_sequence_form(game)
        assert eq.success
        assert eq.value == pytest.approx(v, abs=TOL)
        assert float(row @ M @ col) == pytest.approx(v, abs=TOL)
        assert G.max() <= eq.value + TOL
        checked += 1
        if checked == 3:
            break
    assert checked == 3


def _oracle_value(game):
    """The explicit LP's value over every pure history strategy (dominance-reduced)."""
    powers = _powers(game)
    strategies = _strategies(game, powers)
    R, J, _, G = _tables(game, strategies)
    # with ε = 0 Eve's guess does not enter the payoff: one rule is all of them
    guesses = _undominated(J) if game.epsilon > 0 else [[0]] * len(J[0])
    assert len(strategies) * _n_columns(guesses) <= 200_000  # keep the oracle cheap
    M = _payoff_matrix(game, R, J, guesses)
    sol = solve_matrix_game(M)
    assert sol.success
    return sol.value, G


CYCLE = [[0.0, 1.0], [1.0, 0.0]]
EDGE_CASES = [
    # (P, mu0, horizon, D, beta, epsilon, t_max)
    ([[0.7, 0.3], [0.4, 0.6]], [0.5, 0.5], 1, 0, 0.5, 1.0, 1),  # one step, one pull
    ([[0.7, 0.3], [0.4, 0.6]], [0.2, 0.8], 1, 2, 0.5, 1.0, 3),  # D and T_max past N
    ([[0.5, 0.3, 0.2], [0.1, 0.8, 0.1], [0.3, 0.3, 0.4]], [0.3, 0.3, 0.4], 3, 0, 0.4, 0.5, 1),
    ([[0.7, 0.3], [0.4, 0.6]], [0.5, 0.5], 2, 4, 0.3, 0.8, 5),
    ([[0.9, 0.1], [0.2, 0.8]], [0.6, 0.4], 3, 1, 0.2, 0.6, 4),  # T_max > N
    ([[0.5, 0.3, 0.2], [0.1, 0.8, 0.1], [0.3, 0.3, 0.4]], [0.3, 0.3, 0.4], 3, 1, 0.3, 0.0, 2),
    ([[0.9, 0.1], [0.2, 0.8]], [0.6, 0.4], 3, 0, 0.0, 0.5, 2),  # free pulls
    ([[0.9, 0.1], [0.2, 0.8]], [0.6, 0.4], 3, 1, 2.0, 0.5, 2),  # pulls cost more than 1
    (CYCLE, [1.0, 0.0], 4, 0, 0.5, 1.0, 3),  # deterministic chain, known start
    (CYCLE, [0.5, 0.5], 3, 2, 0.1, 2.0, 2),  # deterministic chain, unknown start
    ([[0.0, 1.0], [0.5, 0.5]], [0.6, 0.4], 3, 0, 1.2, 0.3, 3),
]


@pytest.mark.parametrize("case", range(len(EDGE_CASES)))
def test_edge_cases_against_the_explicit_lp(case):
    P, mu0, N, D, beta, eps, T = EDGE_CASES[case]
    game = TimingGame(MarkovSource(np.array(P), np.array(mu0)), horizon=N, D=D, beta=beta,
                      epsilon=eps, t_max=T)
    v, G = _oracle_value(game)
    for generation in (False, True):
        eq = solve_sequence_form(game, generation=generation)
        assert eq.success, eq.certificate
        assert eq.value == pytest.approx(v, abs=TOL)
    if eps == 0:  # Eve does not matter: the best pure strategy
        assert v == pytest.approx(G.max(), abs=TOL)
    assert bob_tree(game).n_sequences == _count_sequences(game, _powers(game))


# --------------------------------------------------------------------------- 2. stationary


def _stationary_oracle(game):
    """``(R (B,), J (B, K, S))`` over every stationary σ, each σ evaluated as a chooser."""
    sigmas = list(itertools.product(range(1, game.t_max + 1), repeat=game.n_states))
    evs = [evaluate_history_dependent(game, lambda times, states, s=sig: s[states[-1]])
           for sig in sigmas]
    obs = sorted({(t, o) for ev in evs for t, pats in enumerate(ev.patterns) for o in pats})
    index = {k: i for i, k in enumerate(obs)}
    J = np.zeros((len(evs), len(obs), game.n_states))
    for b, ev in enumerate(evs):
        for t, pats in enumerate(ev.patterns):
            for k, o in enumerate(pats):
                J[b, index[(t, o)]] = ev.joint[t][k]
    return np.array([ev.reward for ev in evs]), J, sigmas


@pytest.mark.parametrize("i", range(N_ORACLE))
def test_history_value_is_at_least_the_stationary_value_oracle_instances(i):
    inst = _oracle_instance(i)
    game = inst["game"]
    st = solve_equilibrium(game)
    assert st.success
    # stationary mixtures are mixtures of pure history strategies: the oracle's LP bounds it
    assert st.value <= inst["value"] + TOL
    assert solve_equilibrium(game, bob="history").value >= st.value - TOL


@pytest.mark.parametrize("chunk", range(4))
def test_history_value_is_at_least_the_stationary_value_random_games(chunk):
    rng = np.random.default_rng([2027, 13, 2, chunk])
    for _ in range(12):
        game = _random_game(rng, N=int(rng.integers(3, 8)))
        st = solve_equilibrium(game)
        h = solve_equilibrium(game, bob="history")
        gen = solve_sequence_form(game, generation=True)
        assert st.success and h.success and gen.success
        assert h.value >= st.value - TOL
        assert gen.value == pytest.approx(h.value, abs=TOL)
        # the best stationary policy, as a chooser, is one of Bob's history strategies
        best = st.tables.policies[int(np.argmax(st.bob_strategy))]
        ev = evaluate_history_dependent(game, lambda times, states, s=best: int(s[states[-1]]))
        assert ev.guaranteed_payoff <= h.value + TOL


# --------------------------------------------------------------------------- 3. docs chooser


def test_the_docs_chooser_is_within_the_history_value():
    # docs/game.md §3: "σ = (2, 3) for the first interval, (3, 3) after it" guarantees
    # 0.795 > 0.645 (the stationary value); the sequence form must be at least as good
    src = MarkovSource(np.array([[0.0, 1.0], [0.5, 0.5]]), np.array([0.6, 0.4]))
    game = TimingGame(src, horizon=5, D=0, beta=1.2, epsilon=0.3, t_max=3)

    def chooser(times, states):
        return ((2, 3) if len(times) == 1 else (3, 3))[states[-1]]

    g = evaluate_history_dependent(game, chooser).guaranteed_payoff
    assert g == pytest.approx(0.795, abs=1e-12)
    h = solve_equilibrium(game, bob="history")
    assert h.success
    assert g <= h.value + 1e-9
    assert solve_equilibrium(game).value == pytest.approx(0.645, abs=1e-9)
    # and the history value is the best pure history strategy's guarantee here (no strategy
    # is better than the chooser): brute force over all of them
    powers = _powers(game)
    strategies = _strategies(game, powers)
    assert len(strategies) == _count_strategies(game, powers)
    best = max(evaluate_history_dependent(game, _chooser(d)).guaranteed_payoff
               for d in strategies)
    assert best <= h.value + TOL
    assert h.value == pytest.approx(0.795, abs=TOL)
    assert best == pytest.approx(0.795, abs=TOL)


# --------------------------------------------------------------------------- 4. ADE


@pytest.mark.parametrize("chunk", range(4))
def test_ade_never_beats_the_history_value(chunk):
    # as docs/scripts/ade_vs_equilibrium.py: 3 states, D = 1, random β, ε, thresholds and
    # Eve model; 15 games per chunk, 60 in all, N = 5 or 6
    for k in range(15):
        i = 15 * chunk + k
        rng = np.random.default_rng([2027, 13, 4, i])
        src = MarkovSource(random_ergodic(3, rng, density=0.5))
        beta = float(rng.uniform(0.2, 1.2))
        eps = float(rng.choice([0.1, 0.5, 1.0, 2.0]) * rng.uniform(0.5, 1.5))
        lo = float(rng.choice([0.0, 0.2, 0.4]))
        hi = lo + float(rng.choice([0.0, 0.2, 0.4]))
        eve = str(rng.choice(["naive", "aware"]))
        game = TimingGame(src, horizon=5 + i % 2, D=1, beta=beta, epsilon=eps, t_max=3)
        baselines = schedule_baselines(SchedulingProblem(src, beta=beta, t_max=3))
        ade = ADE.from_baselines(baselines, l_min=lo, l_max=hi, D=game.D, eve=eve)
        g = evaluate_history_dependent(game, ade_chooser(src, ade)).guaranteed_payoff
        h = solve_equilibrium(game, bob="history")
        assert h.success, h.certificate
        assert g <= h.value + TOL, (i, g, h.value)


# --------------------------------------------------------------------------- 5. certificates


@pytest.mark.parametrize("i", range(N_ORACLE))
def test_pure_plans_match_the_evaluator(i):
    # every pure strategy's plan on the tree: reward, Eve's joint and guarantee equal the
    # independent enumeration's
    inst = _oracle_instance(i)
    game = inst["game"]
    tree = bob_tree(game)
    index = {k: n for n, k in enumerate(tree.observations)}
    perm = [index[k] for k in inst["obs"]]
    for b, d in enumerate(inst["strategies"]):
        plan = _plan(tree, d)
        assert plan.sum() == len(d)  # one sequence per history the strategy reaches
        assert float(tree.reward @ plan) == pytest.approx(inst["R"][b], abs=1e-12)
        J = (tree.joint @ plan).reshape(tree.n_observations, game.n_states)
        np.testing.assert_allclose(J[perm], inst["J"][b], atol=1e-12)
        assert history_guarantee(tree, plan) == pytest.approx(inst["G"][b], abs=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_pure_plans_match_the_evaluator_with_long_delays(seed):
    # D >= 2 and N >= 4: Eve sees pulls after a hidden step t, so the law of s(t) must be
    # the bridge between pulls (with D = 1 the bridge sums out of every realization plan)
    rng = np.random.default_rng([2027, 13, 9, seed])
    checked = 0
    while checked < 3:
        game = _random_game(rng, N=int(rng.integers(4, 7)), D=int(rng.integers(2, 4)))
        powers = _powers(game)
        if _count_strategies(game, powers) > 20_000:
            continue
        strategies = _strategies(game, powers)
        pick = rng.choice(len(strategies), size=min(40, len(strategies)), replace=False)
        tree = bob_tree(game)
        index = {k: n for n, k in enumerate(tree.observations)}
        for b in pick:
            d = strategies[int(b)]
            ev = evaluate_history_dependent(game, _chooser(d))
            plan = _plan(tree, d)
            assert float(tree.reward @ plan) == pytest.approx(ev.reward, abs=1e-12)
            J = (tree.joint @ plan).reshape(tree.n_observations, game.n_states)
            seen = np.zeros(tree.n_observations, dtype=bool)
            for t, pats in enumerate(ev.patterns):
                for k, o in enumerate(pats):
                    np.testing.assert_allclose(J[index[(t, o)]], ev.joint[t][k], atol=1e-12)
                    seen[index[(t, o)]] = True
            assert np.all(J[~seen] == 0)  # no mass where this strategy never goes
            assert history_guarantee(tree, plan) == pytest.approx(ev.guaranteed_payoff,
                                                                  abs=1e-12)
        checked += 1


@pytest.mark.parametrize("i", range(N_ORACLE))
def test_best_response_matches_brute_force(i):
    inst = _oracle_instance(i)
    game = inst["game"]
    tree = bob_tree(game)
    index = {k: n for n, k in enumerate(tree.observations)}
    perm = [index[k] for k in inst["obs"]]
    rng = np.random.default_rng([2027, 13, 5, i])
    K, S = tree.n_observations, game.n_states
    for q in (rng.dirichlet(np.ones(S), size=K), np.full((K, S), 1.0 / S),
              np.eye(S)[rng.integers(S, size=K)]):
        # payoff of every pure strategy against q, from the enumerated joints
        brute = inst["R"] - game.epsilon * np.einsum("bks,ks->b", inst["J"], q[perm])
        value, plan = history_best_response(tree, q)
        assert value == pytest.approx(brute.max(), abs=1e-12)
        # the plan is pure, and it is one of the strategies attaining the maximum
        assert set(np.unique(plan)) <= {0.0, 1.0}
        hits = [b for b, d in enumerate(inst["strategies"])
                if np.array_equal(_plan(tree, d), plan)]
        assert len(hits) == 1
        assert brute[hits[0]] == pytest.approx(brute.max(), abs=1e-12)


@pytest.mark.parametrize("i", range(N_ORACLE))
def test_certificate_detects_perturbed_strategies(i):
    inst = _oracle_instance(i)
    game = inst["game"]
    eq = solve_sequence_form(game)
    tree, v, cert = eq.tree, eq.value, eq.certificate
    # the certificate is what the two recomputed guarantees say
    assert cert.passed and cert.max_deviation_gain <= TOL
    assert cert.bob_guarantee == pytest.approx(history_guarantee(tree, eq.plan), abs=1e-12)
    assert cert.eve_guarantee == pytest.approx(history_best_response(tree, eq.eve_strategy)[0],
                                               abs=1e-12)
    # Bob's plan replaced by the worst pure strategy's plan (suboptimal whenever the
    # oracle says it guarantees less than the value)
    b = int(np.argmin(inst["G"]))
    gap = v - history_guarantee(tree, _plan(tree, inst["strategies"][b]))
    assert gap == pytest.approx(v - inst["G"][b], abs=1e-9)
    if inst["G"][b] < v - 1e-6:
        assert gap > TOL
    if i < N_MIXED:  # no pure plan is optimal: the best one fails too
        best = int(np.argmax(inst["G"]))
        assert v - history_guarantee(tree, _plan(tree, inst["strategies"][best])) > 1e-5
    # Eve's strategy replaced by the uniform guess: Bob's best response gains unless the
    # uniform guess happens to be optimal for Eve (the oracle decides)
    K, S = tree.n_observations, game.n_states
    index = {k: n for n, k in enumerate(tree.observations)}
    perm = [index[k] for k in inst["obs"]]
    q = np.full((K, S), 1.0 / S)
    brute = float((inst["R"] - game.epsilon * np.einsum("bks,ks->b", inst["J"], q[perm])).max())
    gain = history_best_response(tree, q)[0] - v
    assert gain == pytest.approx(brute - v, abs=1e-9)
    if brute > v + 1e-6:
        assert gain > TOL


def test_uniform_eve_is_detected_somewhere():
    # the uniform-q perturbation above must bite on some instances, or it tests nothing
    bites = 0
    for i in range(N_MIXED):
        inst = _oracle_instance(i)
        game = inst["game"]
        q = np.full((len(inst["obs"]), game.n_states), 1.0 / game.n_states)
        brute = (inst["R"] - game.epsilon * np.einsum("bks,ks->b", inst["J"], q)).max()
        bites += brute > inst["value"] + 1e-4
    assert bites >= 3


def _observations_count(game):
    """Eve's information sets (t, o) some Bob strategy reaches, counted combinatorially:
    pull times from 0 with gaps in 1..T_max, all ≤ L_t, the last one followed by a gap
    that can pass L_t."""
    N, T = game.horizon, game.t_max

    @functools.cache
    def count(last, L):
        n = 1 if last + T > L else 0
        return n + sum(count(last + tau, L) for tau in range(1, T + 1) if last + tau <= L)

    return sum(count(0, game.observation_end(t)) for t in range(N))


@pytest.mark.parametrize("seed", range(6))
def test_size_guard_counts_exactly(seed):
    rng = np.random.default_rng([2027, 13, 6, seed])
    for _ in range(5):
        game = _random_game(rng, N=int(rng.integers(3, 9)), T=int(rng.integers(1, 5)))
        n = _count_sequences(game, _powers(game))
        tree = bob_tree(game, max_sequences=n)  # exactly at the limit: built
        assert tree.n_sequences == n
        assert tree.n_observations == _observations_count(game)
        if n == 1:
            continue
        for call, kw in ((bob_tree, {}), (solve_sequence_form, {}),
                         (solve_equilibrium, {"bob": "history"})):
            with pytest.raises(InvalidArgument) as err:
                call(game, max_sequences=n - 1, **kw)
            assert err.value.argument == "max_sequences"
            assert str(n) in str(err.value) or f"{n:.4g}" in str(err.value)


def test_size_guard_refuses_before_building():
    # 3 states, N = 40, T_max = 4: astronomically many sequences, refused at once
    import time

    game = TimingGame(MarkovSource(random_ergodic(3, 0, density=1.0)), horizon=40, D=1,
                      beta=0.5, epsilon=0.5, t_max=4)
    t0 = time.perf_counter()
    with pytest.raises(InvalidArgument) as err:
        bob_tree(game)
    assert err.value.argument == "max_sequences"
    assert time.perf_counter() - t0 < 5.0


@pytest.mark.parametrize("seed", range(4))
def test_plan_is_a_realization_plan_and_behavioural_laws_sum_to_one(seed):
    rng = np.random.default_rng([2027, 13, 7, seed])
    for _ in range(6):
        game = _random_game(rng, N=int(rng.integers(3, 7)))
        powers = _powers(game)
        eq = solve_sequence_form(game)
        tree, r = eq.tree, eq.plan
        assert eq.success
        assert np.all(r >= -1e-9)
        # the tree's structure, checked against the chain: a child history extends its
        # parent's by (t_k + τ, s'), and its chance probability by P^τ[s_k, s']
        mu0 = np.asarray(game.source.mu0)
        assert tree.n_infosets == len(set(tree.histories))
        for i, (times, states) in enumerate(tree.histories):
            p = tree.parent[i]
            if p < 0:
                assert times == (0,) and tree.chance[i] == pytest.approx(mu0[states[0]])
                continue
            j = tree.seq_infoset[p]
            ptimes, pstates = tree.histories[j]
            tau = int(tree.seq_tau[p])
            assert times == (*ptimes, ptimes[-1] + tau) and states[:-1] == pstates
            assert tree.chance[i] == pytest.approx(
                tree.chance[j] * powers[tau][pstates[-1], states[-1]], rel=1e-12)
        # flow: Bob's sequences at a history carry exactly what reaches it
        for i in range(tree.n_infosets):
            out = r[tree.seq_infoset == i].sum()
            into = 1.0 if tree.parent[i] < 0 else r[tree.parent[i]]
            assert out == pytest.approx(into, abs=1e-9)
        # behavioural laws: one per history reached, each sums to 1
        beh = eq.behavioural()
        reached = {tree.histories[i] for i in range(tree.n_infosets)
                   if (1.0 if tree.parent[i] < 0 else r[tree.parent[i]]) > 1e-9}
        assert set(beh) == reached
        for h, law in beh.items():
            assert sum(law.values()) == pytest.approx(1.0, abs=1e-6)
            assert set(law) <= set(_actions(h[0][-1], game))
        assert isinstance(eq.describe(), str) and eq.describe().count("\n") == len(beh) - 1


# --------------------------------------------------------------------------- 6. observation


def _blind_accuracy(game):
    """Eve guessing argmax Pr(s(t)) at each t, ignoring the pulls."""
    P = np.asarray(game.source.P, dtype=float)
    mu = np.asarray(game.source.mu0, dtype=float)
    total = 0.0
    for _ in range(game.horizon):
        total += mu.max()
        mu = mu @ P
    return total


def _stationary_lp(game):
    """Over stationary σ, from the enumerated joints: (value, min and max of Eve's MAP
    accuracy over Bob's equilibrium mixtures) by two LPs written here."""
    from scipy.optimize import linprog

    R, J, _ = _stationary_oracle(game)
    B, K, S = J.shape
    eps = game.epsilon
    C = J.transpose(1, 2, 0).reshape(K * S, B)
    E = np.kron(np.eye(K), np.ones((S, 1)))
    A_ub = np.hstack([C, -E])
    A_eq = np.concatenate([np.ones(B), np.zeros(K)])[None]
    bounds = [(0, None)] * B + [(None, None)] * K
    res = linprog(np.concatenate([-R, np.full(K, eps)]), A_ub=A_ub, b_ub=np.zeros(K * S),
                  A_eq=A_eq, b_eq=[1.0], bounds=bounds, method="highs")
    v = -res.fun
    # among the mixtures guaranteeing v (up to 1e-9): the least MAP accuracy Eve can get
    A2 = np.vstack([A_ub, np.concatenate([-R, np.full(K, eps)])[None]])
    b2 = np.concatenate([np.zeros(K * S), [-(v - 1e-9)]])
    low = linprog(np.concatenate([np.zeros(B), np.ones(K)]), A_ub=A2, b_ub=b2, A_eq=A_eq,
                  b_eq=[1.0], bounds=bounds, method="highs")
    assert res.status == 0 and low.status == 0
    return v, low.fun


def _map_accuracy(J):
    return float(J.max(axis=1).sum())


def test_observation_map_equals_blind_fails_at_some_stationary_equilibria():
    # Issue 13's observation: "at the stationary equilibrium, Eve's MAP accuracy equals her
    # blind accuracy". Refuted: on this chain, EVERY stationary equilibrium mixture lets
    # Eve's MAP guesses beat the blind ones (the LP minimising her accuracy over Bob's
    # optimal face stays above blind), at ε = 0.7 and ε = 1.0; it holds once ε is large
    # enough that Bob hides completely (here by ε = 1.5), and at ε = 0.7 the history
    # equilibrium hides completely while earning more.
    src = MarkovSource(np.array([[0.0, 1.0], [0.6, 0.4]]), np.array([0.5, 0.5]))
    blind = None
    for eps, leak in ((0.7, 0.0353246), (1.0, 0.0071111), (1.5, 0.0), (5.0, 0.0)):
        game = TimingGame(src, horizon=4, D=0, beta=0.2, epsilon=eps, t_max=2)
        blind = _blind_accuracy(game)
        assert blind == pytest.approx(0.5 + 0.7 + 0.58 + 0.652, abs=1e-12)  # 2.432
        v, low = _stationary_lp(game)
        eq = solve_equilibrium(game)
        assert eq.value == pytest.approx(v, abs=TOL)
        got = _map_accuracy(mixture_joint(eq.tables, eq.bob_strategy))
        assert low - blind == pytest.approx(leak, abs=1e-6)
        assert got >= low - 1e-7  # the solver's equilibrium is on the same face
        if leak > 0:
            assert got > blind + 1e-3
        else:
            assert got == pytest.approx(blind, abs=1e-7)
    game = TimingGame(src, horizon=4, D=0, beta=0.2, epsilon=0.7, t_max=2)
    h = solve_equilibrium(game, bob="history")
    Jh = (h.tree.joint @ h.plan).reshape(h.tree.n_observations, 2)
    assert h.value > solve_equilibrium(game).value + 0.03
    assert _map_accuracy(Jh) == pytest.approx(blind, abs=1e-7)


def test_observation_on_random_games():
    # Over random games the observation holds at most equilibria but not all: Eve's MAP
    # accuracy is never below blind; in about one game in ten it is strictly above blind
    # on Bob's whole optimal face (not an artefact of the solver's choice of equilibrium);
    # and it equals blind once ε is large (here ε = 50: Bob hides completely).
    rng = np.random.default_rng([2027, 13, 8])
    leaky, n_games = [], 80
    for _ in range(n_games):
        game = _random_game(rng, N=int(rng.integers(3, 6)), S=2 + int(rng.random() < 0.4))
        blind = _blind_accuracy(game)
        _, low = _stationary_lp(game)
        assert low >= blind - 1e-7
        if low > blind + 1e-6:
            leaky.append(low - blind)
        big = TimingGame(game.source, horizon=game.horizon, D=game.D, beta=game.beta,
                         epsilon=50.0, t_max=game.t_max)
        _, low_big = _stationary_lp(big)
        assert low_big == pytest.approx(blind, abs=1e-7)
    assert 1 <= len(leaky) <= n_games // 4
