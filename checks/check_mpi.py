"""Bob's scheduler: MPI's certificate, its optimality, and Talli et al.'s Th. 2 (the
optimal schedule beats periodic polling): ``proofs/talli_optimal_vs_periodic.md``."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from goeformal.testing import properties as pr
from goeformal.testing import strategies as gs

from . import search

_CHAINS = st.one_of(gs.ergodic_chains(), gs.with_zeros_chains(), gs.near_deterministic_chains())

PROBLEMS = gs.scheduling_cases(_CHAINS)
SMALL_PROBLEMS = gs.scheduling_cases(_CHAINS, policies_limit=81)
WITH_POLICY = PROBLEMS.flatmap(
    lambda c: st.tuples(st.just(c), gs.timing_policies(c.chain.n, t_max=c.t_max))
)


def bellman(case, **impl):
    pr.prop_mpi_bellman(case.problem, **impl)


@given(PROBLEMS)
def test_mpi_bellman_residual(case):
    """||T V - V|| of MPI's values (operator written here) is below (1 + γ) tol / 2."""
    bellman(case)


def optimal(case, **impl):
    pr.prop_mpi_optimal_discounted(case.problem, **impl)


@given(SMALL_PROBLEMS)
def test_mpi_optimal_over_all_timing_policies(case):
    """Discounted value from μ0: MPI >= every one of the t_max^|S| timing policies."""
    optimal(case)


def beats_periodic(case, **impl):
    pr.prop_mpi_beats_periodic_discounted(case.problem, **impl)


@given(PROBLEMS)
def test_mpi_beats_periodic_discounted(case):
    """Talli et al. Th. 2, discounted criterion from the same start: holds."""
    beats_periodic(case)


def metrics(args, **impl):
    case, policy = args
    pr.prop_metrics_match(case.problem, policy, **impl)


@given(WITH_POLICY)
def test_policy_metrics_match_reference(args):
    """goeformal's exact average reward / discounted value = the per-step chain here."""
    metrics(args)


def best_periodic(case, **impl):
    pr.prop_best_periodic(case.problem, **impl)


@given(PROBLEMS)
def test_best_periodic_is_best(case):
    best_periodic(case)


def test_mpi_below_periodic_on_average_exists():
    """Talli et al. Th. 2 on the long-run average reward fails for γ < 1: an ergodic chain
    where the discount-optimal schedule averages less than the best periodic one."""
    strategy, condition = search.SEARCHES["talli_average"]
    case = search.find_example(strategy, condition, shrink=False)
    gap = pr.average_gap(case.problem)
    assert gap < 0
    print("average-reward counterexample:", case, "gap", gap)
