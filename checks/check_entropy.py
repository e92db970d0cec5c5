"""H(τ), the entropy of Bob's inter-pull interval (Fig. 2a of the paper)."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from goeformal.scheduling import TimingPolicy
from goeformal.testing import properties as pr
from goeformal.testing import strategies as gs

_ANY = st.one_of(
    gs.ergodic_chains(), gs.with_zeros_chains(), gs.periodic_chains(), gs.reducible_chains()
)

POLICIES = gs.scheduling_cases(_ANY).flatmap(
    lambda c: st.tuples(st.just(c), gs.timing_policies(c.chain.n, t_max=c.t_max))
)
PERIODIC = gs.scheduling_cases(_ANY).flatmap(
    lambda c: st.tuples(
        st.just(c),
        st.integers(1, c.t_max).map(lambda T: TimingPolicy(np.full(c.chain.n, T), c.t_max)),
    )
)


def entropy_tau(args, **impl):
    case, policy = args
    pr.prop_entropy_tau(case.problem, policy, **impl)


@given(POLICIES)
def test_entropy_tau_bounds(args):
    """H(τ), the τ law and the epoch law equal an independent computation from P^σ(s)
    (goeformal.testing.oracles.tau_reference); 0 <= H(τ) <= log2 #{distinct σ},
    H(τ) <= H(epoch law)."""
    entropy_tau(args)


@given(PERIODIC)
def test_entropy_tau_periodic_is_zero(args):
    entropy_tau(args)
