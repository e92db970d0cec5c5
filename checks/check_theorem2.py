"""Theorem 2 (periodic polling leaks nothing asymptotically), with the hypotheses it
needs: ``proofs/theorem2_periodic_polling.md``. Erratum 6: ``docs/errata.md``, item 6.

Each check is ``@given(STRATEGY) def test_x(args): x(args)``; ``x`` forwards keyword
arguments to the property so that ``checks/test_mutants.py`` can run the same check on
the same strategy with a broken implementation.
"""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given
from hypothesis import strategies as st

from goeformal.chains import MarkovSource, stationary_distribution
from goeformal.testing import oracles as orc
from goeformal.testing import properties as pr
from goeformal.testing import strategies as gs

from . import search

# --------------------------------------------------------------------------- Lemma 1

BLIND = st.tuples(
    gs.eve_cases(gs.any_chains(), n_max=30, paths_limit=10**40, policy="periodic", t_max_max=5),
    st.integers(0, 5),
    st.integers(0, 2),
)


def blind(args, **impl):
    case, D, extra = args
    pr.prop_pp_blind(
        case.source, case.sigma[0], case.t_max + extra, D, np.asarray(case.path), **impl
    )


@given(BLIND)
def test_pp_beliefs_are_blind(args):
    """Any chain, any μ0, any T and D: the PP pattern is deterministic and Eve's beliefs
    are μ0 P^(n-d) (Lemma 1)."""
    blind(args)


# --------------------------------------------------------------------------- Theorem 2(a)

FA_BOUND = st.tuples(search.pp_cases(gs.any_chains()), st.integers(0, 5), st.integers(0, 60))


def fa_bound(args, **impl):
    case, D, n = args
    mu = orc.cesaro_law(case.chain.P, np.asarray(case.mu0))
    pr.prop_pp_fannes_bound(case.source, mu, case.period, D, n, **impl)


@given(FA_BOUND)
def test_pp_fannes_audenaert_bound(args):
    """|L_E(n; D)| <= max_d FA(TV(μ0 P^(n-d), μ)) / H(μ) at every n, any chain."""
    fa_bound(args)


# --------------------------------------------------------------------------- Theorem 2(b)

VANISH = st.tuples(
    search.pp_cases(
        st.one_of(
            gs.ergodic_chains(),
            gs.near_deterministic_chains(ergodic=True),
            gs.reducible_chains(),
        )
    ),
    st.integers(0, 5),
    st.sampled_from([1e-2, 1e-3, 1e-4]),
)


def vanish(args, **impl):
    case, D, eps = args
    mu = orc.cesaro_law(case.chain.P, np.asarray(case.mu0))
    assume(pr.blind_settling_time(case.chain.P, case.source.mu0, mu, eps, 400) is not None)
    pr.prop_pp_vanishes(case.source, mu, case.period, D, eps, **impl)


@given(VANISH)
def test_pp_leakage_vanishes(args):
    """Aperiodic recurrent classes (ergodic, or reducible with aperiodic blocks and μ the
    long-run law from μ0): once the blind law is within eps of μ (no later than the
    mixing time) the leakage stays below FA(eps) / H(μ)."""
    vanish(args)


# --------------------------------------------------------------------------- Theorem 2(d)

ZERO = st.tuples(
    st.one_of(
        gs.ergodic_chains(),
        gs.periodic_chains(),
        gs.reducible_chains(),
        gs.near_deterministic_chains(ergodic=True),
    ),
    st.integers(0, 9),
    st.integers(1, 5),
    st.integers(0, 5),
    st.integers(0, 60),
)


def zero(args, **impl):
    chain, w, period, D, n = args
    start = gs.stationary_of(chain, (w / 9, 1 - w / 9) if chain.blocks else None)
    mu = stationary_distribution(chain.P, start if chain.blocks else None)
    assert np.abs(mu @ chain.P - mu).max() <= 1e-13, "goeformal's μ is not stationary"
    src = MarkovSource(chain.P, mu)
    assume(src.stationary_entropy > 1e-9)
    pr.prop_pp_zero_from_stationary(src, period, D, n, **impl)


@given(ZERO)
def test_pp_zero_from_stationary(args):
    """μ0 = μ, any recurrent chain (periodic and reducible included): L_E = 0 to 1e-12 at
    every n. μ0 is goeformal's stationary law (for a reducible chain the long-run law from
    a mixture of the blocks), checked to be stationary first."""
    zero(args)


# --------------------------------------------------------------------------- Theorem 2(c)


@st.composite
def periodic_with_mu0(draw):
    chain = draw(gs.periodic_chains())
    if draw(st.booleans()):
        mu0 = draw(gs.distributions(chain.n))
    else:  # mass 1/d on every cyclic class, arbitrary inside
        d = chain.period
        mu0 = np.zeros(chain.n)
        for r in range(d):
            block = tuple(i for i in range(chain.n) if chain.labels[i] == r)
            mu0 += draw(gs.distributions(chain.n, support=block)) / d
    return chain, mu0, draw(st.integers(1, 5))


DICHOTOMY = periodic_with_mu0()


def dichotomy(args, **impl):
    chain, mu0, period = args
    pr.prop_periodic_dichotomy(MarkovSource(chain.P, mu0), chain.labels, period, **impl)


@given(DICHOTOMY)
def test_pp_periodic_dichotomy(args):
    """Irreducible periodic chain: the PP leakage (D = d - 1) tends to 0 iff μ0 is
    balanced over the cyclic classes, and to a positive limit otherwise."""
    dichotomy(args)


# --------------------------------------------------------------------------- the bound itself

FA_PAIRS = st.integers(2, 6).flatmap(lambda n: st.tuples(gs.distributions(n), gs.distributions(n)))


def fa_pairs(args, **impl):
    pr.prop_fannes_audenaert(*args, **impl)


@given(FA_PAIRS)
def test_fannes_audenaert_inequality(args):
    """The reference bound holds, |H(p) - H(q)| <= FA(TV(p, q)) (the checks above use it)."""
    fa_pairs(args)


# --------------------------------------------------------------------------- erratum 6


def test_theorem2_counterexample_exists():
    """A recurrent (periodic) chain with μ0 != μ on which PP leaks forever."""
    strategy, condition = search.SEARCHES["theorem2_periodic"]
    case = search.find_example(strategy, condition, shrink=False)
    assert np.abs(np.asarray(case.mu0) - gs.stationary_of(case.chain)).max() > 0
    masses = pr.cyclic_masses(case.chain.labels, case.mu0)
    assert np.abs(masses - 1 / case.chain.period).max() > 0  # unbalanced, as 2(c) says
    print("Theorem 2 counterexample:", case)


def test_paper_equations_make_pp_leak_exists():
    """The paper's proof says the backward pass is blind under PP; its in-between formula
    (product of epoch marginals) is not: on an ergodic chain it keeps a positive PP
    leakage forever (D >= 1) while the exact leakage is 0."""
    strategy, condition = search.SEARCHES["paper_pp_leaks"]
    case, D = search.find_example(strategy, condition, shrink=False)
    print("paper's equations leak under PP:", case, "D =", D)
