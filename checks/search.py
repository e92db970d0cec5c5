"""Existence claims, settled with :func:`hypothesis.find`.

Each ``SEARCHES`` entry is ``(strategy, condition)``: the errata claim that some input
satisfies ``condition``. The ``check_*exists`` checks assert that the search finds one
(``find`` raises ``NoSuchExample`` otherwise, so the check fails);
``python -m checks.minimal_examples`` prints the shrunk, minimal example of each, as
quoted in ``docs/errata.md`` (items 6, 8, 10 and the appendix);
``checks/test_mutants.py`` shows that a search comes back empty where the claim is false
(e.g. the Theorem 2 counterexample on ergodic chains).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from hypothesis import Phase, assume, find, settings
from hypothesis import strategies as st

import goeformal.eavesdropping as ev
import goeformal.scheduling as sch
from goeformal.chains import MarkovSource
from goeformal.testing import properties as pr
from goeformal.testing import strategies as gs

#: Steps after which a leakage that tends to 0 must be small on the drawn chains (their
#: cyclic blocks mix in a few dozen steps).
TAIL_START = 200


@dataclass(frozen=True)
class PPCase:
    chain: gs.Chain
    mu0: tuple[float, ...]
    period: int

    @property
    def source(self) -> MarkovSource:
        return MarkovSource(self.chain.P, np.asarray(self.mu0))


@st.composite
def pp_cases(draw, chains: st.SearchStrategy[gs.Chain]) -> PPCase:
    chain = draw(chains)
    mu0 = draw(gs.distributions(chain.n))
    src = MarkovSource(chain.P, mu0)
    assume(src.stationary_entropy > 1e-9)
    return PPCase(chain, tuple(float(x) for x in mu0), draw(st.integers(1, 4)))


def pp_leakage_does_not_vanish(case: PPCase) -> bool:
    """``L_E(n; 0) >= 0.1`` at every ``n`` of ``[TAIL_START, TAIL_START + 2d)``."""
    window = 2 * case.chain.period
    return pr.pp_tail_leakage(case.source, case.period, 0, TAIL_START, window) >= 0.1


def paper_pp_leaks_forever(args: tuple[PPCase, int], smoother: str = "paper") -> bool:
    """Under PP (T >= 2, D >= 1) on an ergodic chain the paper's equations keep
    ``L_E(n; D) > 1e-3`` at every ``n`` of ``[TAIL_START, TAIL_START + 2T)`` while the
    exact leakage is 0 (< 1e-9) there: the product bridge is not blind."""
    case, D = args
    T = case.period
    if T < 2:
        return False
    model = ev.EveModel(case.source, sch.TimingPolicy.periodic(T, case.chain.n, T))
    y = np.arange(TAIL_START + 2 * T) % T == 0
    lp = ev.leakage_trace(model, y, D, smoother=smoother).leakage[TAIL_START:]
    le = ev.leakage_trace(model, y, D).leakage[TAIL_START:]
    return bool(lp.min() > 1e-3 and np.abs(le).max() < 1e-9)


def negative_leakage(args: tuple[gs.EveCase, int]) -> bool:
    case, D = args
    return float(ev.leakage_trace(case.model, case.pulls, D).leakage.min()) < -1e-3


def ends_with_pull_and_bridge_differs(case: gs.EveCase) -> bool:
    y = case.pulls
    return bool(y[-1]) and pr.paper_error(case.model, y, "between") > 1e-3


def uniform_bK_differs(case: gs.EveCase) -> bool:
    return pr.paper_error(case.model, case.pulls, "epochs") > 1e-3


def mpi_below_periodic_on_average(case: gs.SchedulingCase) -> bool:
    return pr.average_gap(case.problem) < -1e-9


SEARCHES: dict[str, tuple[st.SearchStrategy, Callable[[object], bool]]] = {
    # erratum 6: Theorem 2 fails for a periodic chain whose μ0 is unbalanced on the classes
    "theorem2_periodic": (pp_cases(gs.periodic_chains()), pp_leakage_does_not_vanish),
    # erratum 6, the proof: the paper's own equations are not blind under PP
    "paper_pp_leaks": (
        st.tuples(pp_cases(gs.ergodic_chains()), st.integers(1, 3)),
        paper_pp_leaks_forever,
    ),
    # erratum 8: a belief more uniform than μ, even from μ0 = μ
    "negative_leakage_stationary": (
        st.tuples(gs.eve_cases(mu0="stationary"), st.integers(0, 3)),
        negative_leakage,
    ),
    "negative_leakage_any_mu0": (st.tuples(gs.eve_cases(), st.integers(0, 3)), negative_leakage),
    # erratum 3: product of epoch marginals vs exact bridge (silence uninformative)
    "paper_bridge": (gs.eve_cases(), ends_with_pull_and_bridge_differs),
    # erratum 4: uniform b_K at the pull epochs
    "paper_uniform_bK": (gs.eve_cases(), uniform_bK_differs),
    # Talli et al. Th. 2 on the long-run average reward, γ < 1
    "talli_average": (
        gs.scheduling_cases(gs.ergodic_chains(), gammas=(0.3, 0.5, 0.8)),
        mpi_below_periodic_on_average,
    ),
}


def find_example(
    strategy: st.SearchStrategy,
    condition: Callable[[object], bool],
    *,
    budget: int | None = None,
    shrink: bool = True,
):
    """:func:`hypothesis.find` under the current profile (derandomized under ``ci``), with
    ``budget`` examples (default: twice the profile's ``max_examples``). ``shrink=False``
    stops at the first example found (the CI existence checks); the minimal examples
    quoted in the docs are shrunk."""
    cur = settings.default
    phases = (Phase.generate, Phase.shrink) if shrink else (Phase.generate,)
    s = settings(
        cur,
        max_examples=budget if budget is not None else 2 * cur.max_examples,
        database=None,
        phases=phases,
    )
    return find(strategy, condition, settings=s)
