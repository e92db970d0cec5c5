"""Every check can fail: each test runs a check's own runner on the check's own strategy
with a deliberately broken implementation (passed in, or monkeypatched into goeformal),
and asserts that hypothesis finds an input on which the property raises
``AssertionError``. The existence checks are shown to come back empty where the claim
is false (``NoSuchExample``).

The mutants are small and plausible: each is a bug one could write, or a reading of the
paper that the code rejects (argmax for max, uniform b_K, the product bridge).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis.errors import NoSuchExample

import goeformal.eavesdropping as ev
import goeformal.scheduling as sch
from goeformal.chains import entropy_bits

from . import check_entropy as ce
from . import check_mpi as cm
from . import check_smoothing as cs
from . import check_theorem2 as ct
from . import properties as pr
from . import search

BUDGET = 400


def caught(strategy, runner, **impl):
    """Find an example of ``strategy`` on which ``runner(example, **impl)`` fails: its
    property raises ``AssertionError``, or goeformal rejects the input the mutant made
    (``ValueError``, e.g. an impossible pattern). An ``assume`` rejection is no failure;
    any other exception (a mistake in this file) propagates."""

    messages: list[str] = []

    def fails(example) -> bool:
        try:
            runner(example, **impl)
        except (AssertionError, ValueError) as exc:
            messages.append(f"{type(exc).__name__}: {str(exc).splitlines()[0][:200]}")
            return True
        return False

    found = search.find_example(strategy, fails, budget=BUDGET, shrink=False)
    print(f"caught ({messages[-1]}) on: {found}")
    return found


# --------------------------------------------------------------------------- smoothers


def _ignore_silence(self, ep, u):
    """The paper's uniform b_K: the last epoch's emission is all ones."""
    if ep.blind or ep.tau_next is None:
        return np.ones_like(ep.f)
    return (ep.tau_table == ep.tau_next).astype(float)


def test_smoother_that_ignores_the_silence_is_caught(monkeypatch):
    monkeypatch.setattr(ev.EveTracker, "_mask", _ignore_silence)
    caught(cs.CASES, cs.smoother_exact)
    caught(cs.CASES_D, cs.leakage_definition)


def test_paper_method_is_not_the_exact_smoother():
    paper = lambda model, y: ev.smooth(model, y, smoother="paper")  # noqa: E731
    caught(cs.CASES, cs.smoother_exact, smoother=paper)


def test_unnormalised_smoother_is_caught():
    class Unnormalised:
        def __init__(self, res):
            self.posteriors = res.posteriors * math.exp(res.loglik)
            self.loglik = res.loglik

    caught(cs.CASES, cs.distributions, smoother=lambda m, y: Unnormalised(ev.smooth(m, y)))


def test_oracle_that_forgets_mu0_is_caught():
    def uniform_start(model, y):
        n = model.n_states
        src = model.source.with_mu0(np.full(n, 1.0 / n))
        return ev.brute_force_posteriors(ev.EveModel(src, model.policy), y)

    caught(cs.CASES, cs.oracle_exact, oracle=uniform_start)


def _off_by_one_hmm(model):
    """Countdown started at σ(x) instead of σ(x) - 1: pulls one step late."""
    hmm = ev.per_step_hmm(model)
    S, T = model.n_states, model.t_max
    A = np.zeros_like(hmm.transition)
    for x in range(S):
        for c in range(T):
            nxt = min(int(model.policy.sigma[x]), T - 1) if c == 0 else c - 1
            A[x * T + c, np.arange(S) * T + nxt] = model.source.P[x]
    return ev.PerStepHMM(A, hmm.start, hmm.emission, S, T)


def test_off_by_one_per_step_hmm_is_caught():
    caught(cs.CASES, cs.hmm_exact, builder=_off_by_one_hmm)
    caught(cs.JOINT, cs.joint_law, builder=_off_by_one_hmm)


def test_label_dependent_smoother_is_caught():
    def favours_state_0(model, y, **kw):
        res = ev.smooth(model, y, **kw)
        post = 0.99 * res.posteriors
        post[:, 0] += 0.01
        return ev.SmoothingResult(post, res.loglik, res.method)

    caught(cs.RELABEL, cs.relabelling, smoother=favours_state_0)


def _blind_smoother(model, y, **kw):
    """Ignores the pulls: μ0 P^m."""
    post = pr.blind_laws(model.source.P, model.source.mu0, len(y) - 1)
    return ev.SmoothingResult(post, 0.0, "blind")


def test_blind_paper_smoother_is_caught():
    caught(cs.CASES, cs.paper_epochs, smoother=_blind_smoother)
    caught(cs.IID, cs.paper_iid, smoother=_blind_smoother)


# --------------------------------------------------------------------------- leakage


def _argmax_leakage(beliefs, mu_entropy):
    """Eq. (leakage) read literally: the delay d that maximises, not the maximum."""
    h = entropy_bits(np.atleast_2d(np.asarray(beliefs, dtype=float)), axis=1)
    return float(np.argmax(1.0 - np.asarray(h) / mu_entropy))


def test_argmax_leakage_is_caught(monkeypatch):
    monkeypatch.setattr(ev, "leakage_from_beliefs", _argmax_leakage)
    caught(cs.CASES_D, cs.leakage_definition)
    caught(cs.LONG, cs.long_trace)


def test_tracker_pruning_too_early_is_caught(monkeypatch):
    """A tracker that forgets the epoch which still covers the start of the window."""

    def prune_too_early(self):
        lo = self.n - self.D
        while len(self._epochs) >= 2 and self._epochs[1].t <= lo + 1:
            self._epochs.popleft()

    monkeypatch.setattr(ev.EveTracker, "_prune", prune_too_early)
    caught(cs.LONG, cs.long_trace)


def _overconfident(beliefs, mu_entropy):
    """An Eve who squares her beliefs: more leakage than the information she has."""
    b = np.atleast_2d(np.asarray(beliefs, dtype=float)) ** 2
    h = entropy_bits(b / b.sum(axis=1, keepdims=True), axis=1)
    return float(np.max(1.0 - np.asarray(h) / mu_entropy))


def _underconfident(beliefs, mu_entropy):
    """An Eve who mixes her beliefs with the uniform law."""
    b = np.atleast_2d(np.asarray(beliefs, dtype=float))
    b = 0.5 * b + 0.5 / b.shape[1]
    h = entropy_bits(b, axis=1)
    return float(np.max(1.0 - np.asarray(h) / mu_entropy))


def test_pp_that_leaks_is_caught(monkeypatch):
    def leaky_periodic(period, n_states, t_max):
        sigma = np.full(n_states, period)
        sigma[0] = period + 1 if period < t_max else max(1, period - 1)
        return sch.TimingPolicy(sigma, t_max)

    caught(ct.BLIND, ct.blind, periodic=leaky_periodic)
    monkeypatch.setattr(ev, "leakage_from_beliefs", _overconfident)
    caught(ct.FA_BOUND, ct.fa_bound)
    caught(ct.VANISH, ct.vanish)
    caught(ct.ZERO, ct.zero)
    caught(ct.DICHOTOMY, ct.dichotomy)


def test_too_tight_entropy_bound_is_caught():
    caught(ct.FA_PAIRS, ct.fa_pairs, bound=lambda t, k: t * math.log2(max(k - 1, 1)))

    def no_h2_term(P, mu0, mu, n, D):
        laws = pr.blind_laws(P, mu0, n)
        k = P.shape[0]
        return max(
            pr.tv(laws[n - d], mu) * math.log2(max(k - 1, 1)) for d in range(min(D, n) + 1)
        ) / pr.entropy2(mu)

    caught(ct.FA_BOUND, ct.fa_bound, bound=no_h2_term)


def test_underconfident_eve_breaks_the_mean_leakage_bound(monkeypatch):
    monkeypatch.setattr(ev, "leakage_from_beliefs", _underconfident)
    caught(cs.MEAN, cs.mean_leakage)


# --------------------------------------------------------------------------- existence


def test_clipped_leakage_finds_no_negative_leakage(monkeypatch):
    monkeypatch.setattr(
        ev, "leakage_from_beliefs", lambda b, h: max(0.0, pr.leakage_of(np.asarray(b), h))
    )
    strategy, condition = search.SEARCHES["negative_leakage_any_mu0"]
    with pytest.raises(NoSuchExample):
        search.find_example(strategy, condition, budget=BUDGET, shrink=False)


def test_paper_method_equal_to_exact_finds_no_bridge_or_bK_counterexample(monkeypatch):
    """If the paper's equations were the exact smoother, the erratum 3 and 4 searches
    would come back empty."""
    real = ev.smooth
    monkeypatch.setattr(ev, "smooth", lambda model, y, smoother="exact", **kw: real(model, y))
    for name in ("paper_bridge", "paper_uniform_bK"):
        strategy, condition = search.SEARCHES[name]
        with pytest.raises(NoSuchExample):
            search.find_example(strategy, condition, budget=BUDGET, shrink=False)


def test_no_theorem2_counterexample_on_ergodic_chains():
    from . import strategies as gs

    with pytest.raises(NoSuchExample):
        search.find_example(
            search.pp_cases(gs.ergodic_chains()),
            search.pp_leakage_does_not_vanish,
            budget=BUDGET,
            shrink=False,
        )


def test_exact_smoother_does_not_make_pp_leak():
    strategy, _ = search.SEARCHES["paper_pp_leaks"]
    with pytest.raises(NoSuchExample):
        search.find_example(
            strategy,
            lambda a: search.paper_pp_leaks_forever(a, smoother="exact"),
            budget=100,
            shrink=False,
        )


def test_average_optimal_scheduler_has_no_average_counterexample():
    def average_optimal(problem, **kw):
        P, mu0, b = problem.source.P, problem.source.mu0, problem.beta
        sig = max(
            pr.all_timing_policies(problem.n_states, problem.t_max),
            key=lambda s: pr.average_reward(P, mu0, b, s),
        )
        pol = sch.TimingPolicy(sig, problem.t_max)
        return sch.ScheduleResult(np.zeros(0), np.zeros(0, bool), pol, 0, 0.0, True, "avg")

    strategy, _ = search.SEARCHES["talli_average"]
    with pytest.raises(NoSuchExample):
        search.find_example(
            strategy,
            lambda c: pr.average_gap(c.problem, solver=average_optimal) < -1e-9,
            budget=BUDGET,
            shrink=False,
        )


# --------------------------------------------------------------------------- entropy of τ


def test_entropy_of_the_epoch_law_is_caught():
    def wrong_metrics(problem, policy):
        met = sch.policy_metrics(problem, policy)
        return sch.PolicyMetrics(
            met.induced_chain, met.epoch_law, met.tau_law, float(entropy_bits(met.epoch_law)),
            met.transmission_rate, met.average_reward, met.bob_accuracy, met.discounted_value,
        )

    caught(ce.POLICIES, ce.entropy_tau, metrics=wrong_metrics)
    caught(ce.PERIODIC, ce.entropy_tau, metrics=wrong_metrics)


def test_entropy_tau_always_zero_is_caught():
    """``H(τ) ≡ 0`` passes every bound (``0 <= 0 <= log2 k``, ``0 <= H(ν)``, ``0`` for PP);
    only the reference value catches it."""

    def zero_entropy(problem, policy):
        met = sch.policy_metrics(problem, policy)
        return dataclasses.replace(met, entropy_tau=0.0)

    caught(ce.POLICIES, ce.entropy_tau, metrics=zero_entropy)


def test_entropy_tau_under_the_stationary_law_is_caught():
    """The stationary law ``μ`` of ``P`` (the state at a uniformly random step) taken for
    the epoch law ``ν`` (the state received at a pull), and τ's law and ``H(τ)`` computed
    from it: every bound holds (``H(τ) <= H(μ)`` as τ is a function of the state, ``0`` for
    PP), so only the reference catches it. (Reporting the right ``ν`` next to the μ-based
    ``H(τ)`` is caught by ``H(τ) <= H(ν)`` too, on ~9 % of drawn cases.)"""

    def under_mu(problem, policy):
        met = sch.policy_metrics(problem, policy)
        mu = np.asarray(problem.source.stationary)
        law = np.bincount(policy.sigma - 1, weights=mu, minlength=problem.t_max)
        return dataclasses.replace(
            met, epoch_law=mu, tau_law=law, entropy_tau=float(entropy_bits(law))
        )

    caught(ce.POLICIES, ce.entropy_tau, metrics=under_mu)


# --------------------------------------------------------------------------- MPI


def test_mpi_stopping_early_is_caught():
    caught(cm.PROBLEMS, cm.bellman, solver=lambda p, tol: sch.solve_mpi(p, tol=1e-3))


def test_mpi_returning_a_wrong_policy_is_caught():
    def longest_wait(problem, **kw):
        res = sch.solve_mpi(problem, **kw)
        pol = sch.TimingPolicy(np.full(problem.n_states, problem.t_max), problem.t_max)
        return sch.ScheduleResult(res.values, res.pull, pol, res.iterations,
                                  res.bellman_residual, True, "mutant")

    caught(cm.SMALL_PROBLEMS, cm.optimal, solver=longest_wait)
    caught(cm.PROBLEMS, cm.beats_periodic, solver=longest_wait)


def test_ratio_of_averages_bug_is_caught():
    """Average reward as the epoch-law mean of per-epoch reward rates (average of ratios)
    instead of the renewal-reward ratio of means."""

    def average_of_ratios(problem, policy):
        met = sch.policy_metrics(problem, policy)
        sig = policy.sigma
        cum = np.concatenate(
            [np.zeros((problem.n_states, 1)), np.cumsum(problem.map_reward, axis=1)], axis=1
        )
        rate = (cum[np.arange(problem.n_states), sig - 1] + 1 - problem.beta) / sig
        return sch.PolicyMetrics(
            met.induced_chain, met.epoch_law, met.tau_law, met.entropy_tau,
            met.transmission_rate, float(met.epoch_law @ rate), met.bob_accuracy,
            met.discounted_value,
        )

    caught(cm.WITH_POLICY, cm.metrics, metrics=average_of_ratios)


def test_best_periodic_that_always_waits_longest_is_caught():
    def longest(problem):
        pol = sch.TimingPolicy.periodic(problem.t_max, problem.n_states, problem.t_max)
        return pol, sch.policy_metrics(problem, pol)

    caught(cm.PROBLEMS, cm.best_periodic, best=longest)


# --------------------------------------------------------------------------- game


def _game_module():
    return pytest.importorskip("goeformal.game")


def test_game_reward_without_the_first_pull_is_caught(monkeypatch):
    game = _game_module()
    from . import check_game as cg

    real = game.game_tables

    def no_first_pull(g, **kw):
        tab = real(g, **kw)
        return dataclasses.replace(tab, reward=np.asarray(tab.reward) - (1 - g.beta))

    monkeypatch.setattr(game, "game_tables", no_first_pull)
    caught(cg.GAMES, lambda g: cg.tables_match(g))


def test_game_wrong_matrix_shape_is_caught(monkeypatch):
    game = _game_module()
    from . import check_game as cg

    monkeypatch.setattr(
        game, "payoff_matrix_shape", lambda tab: (tab.n_policies, tab.n_states * tab.n_observations)
    )
    caught(cg.GAMES, lambda g: cg.strategy_counts(g))


def test_game_uniform_bob_strategy_is_caught(monkeypatch):
    game = _game_module()
    from . import check_game as cg

    real = game.solve_compact

    def uniform_bob(tab, **kw):
        eq = real(tab, **kw)
        B = tab.n_policies
        return dataclasses.replace(eq, bob_strategy=np.full(B, 1.0 / B))

    monkeypatch.setattr(game, "solve_compact", uniform_bob)
    caught(cg.LP_GAMES, lambda g: cg.equilibrium(g))
