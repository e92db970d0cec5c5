"""Print the minimal example hypothesis finds for each existence claim of
:data:`checks.search.SEARCHES`, with the numbers quoted in ``docs/errata.md``
(items 6, 8, 10 and the appendix).

    .venv/bin/python -m checks.minimal_examples [name ...]

Runs under the ``ci`` profile (derandomized), so the output is the same on every run:
the searches of ``checks/check_*.py`` stop at the first example, this script lets
hypothesis shrink it.
"""

from __future__ import annotations

import sys

import numpy as np
from hypothesis import settings

import goeformal.eavesdropping as ev
import goeformal.scheduling as sch
from goeformal.testing import oracles as orc
from goeformal.testing import properties as pr

from . import (
    conftest,  # noqa: F401  (registers the profiles)
    search,
)


def _fmt(a) -> str:
    return np.array2string(np.asarray(a, dtype=float), precision=6, suppress_small=True)


def report_theorem2(case) -> None:
    src = case.source
    d = case.chain.period
    print("  P =", _fmt(case.chain.P).replace("\n", "\n      "))
    print("  μ0 =", _fmt(case.mu0), " μ =", _fmt(src.stationary), " period d =", d)
    print("  cyclic-class masses of μ0:", _fmt(pr.cyclic_masses(case.chain.labels, case.mu0)))
    n0 = search.TAIL_START
    pol = sch.TimingPolicy.periodic(case.period, src.n_states, case.period)
    y = np.arange(n0 + 2 * d) % case.period == 0
    L = ev.leakage_trace(ev.EveModel(src, pol), y, 0).leakage
    print(f"  L_E(n; 0) for n = {n0}..{n0 + 2 * d - 1}:", _fmt(L[n0:]))
    _, L_inf = pr.periodic_limit_leakage(src.P, src.mu0, case.chain.labels, src.stationary)
    print(f"  limit of L_E(n; D >= {d - 1}):", f"{L_inf:.6f}")


def report_paper_pp(args) -> None:
    case, D = args
    src, T = case.source, case.period
    model = ev.EveModel(src, sch.TimingPolicy.periodic(T, src.n_states, T))
    n0 = search.TAIL_START
    y = np.arange(n0 + 2 * T) % T == 0
    print("  P =", _fmt(case.chain.P).replace("\n", "\n      "))
    print("  μ0 =", _fmt(case.mu0), " μ =", _fmt(src.stationary), f" T = {T}  D = {D}")
    for smoother in ("exact", "paper"):
        L = ev.leakage_trace(model, y, D, smoother=smoother).leakage[n0:]
        print(f"  {smoother:5s} L_E(n; D), n = {n0}..{n0 + 2 * T - 1}:", _fmt(L))


def report_negative(args) -> None:
    case, D = args
    tr = ev.leakage_trace(case.model, case.pulls, D)
    n = int(np.argmin(tr.leakage))
    post, _ = orc.exact_posteriors(case.chain.P, np.asarray(case.mu0), np.asarray(case.sigma),
                                  case.pulls[: n + 1])
    print("  P =", _fmt(case.chain.P).replace("\n", "\n      "))
    print("  μ0 =", _fmt(case.mu0), " μ =", _fmt(case.source.stationary), " σ =", case.sigma)
    print("  pulls =", case.pulls.astype(int).tolist(), " D =", D)
    print("  L_E(n; D) =", _fmt(tr.leakage), f" min at n = {n}")
    print("  posteriors at that n (d = 0..D):", _fmt(post[[n - k for k in range(min(D, n) + 1)]]))
    print(f"  H(μ) = {case.source.stationary_entropy:.6f}")


def report_paper(case) -> None:
    y = case.pulls
    exact, _ = orc.exact_posteriors(case.chain.P, np.asarray(case.mu0), np.asarray(case.sigma), y)
    paper = ev.smooth(case.model, y, smoother="paper").posteriors
    print("  P =", _fmt(case.chain.P).replace("\n", "\n      "))
    print("  μ0 =", _fmt(case.mu0), " σ =", case.sigma, " path =", case.path)
    print("  pulls =", y.astype(int).tolist())
    for m in range(y.size):
        flag = "pull" if y[m] else "    "
        print(f"  m={m} {flag} exact {_fmt(exact[m])}  paper {_fmt(paper[m])}")


def report_talli(case) -> None:
    prob = case.problem
    P, mu0, b, g = prob.source.P, prob.source.mu0, prob.beta, prob.gamma
    res = sch.solve_mpi(prob)
    print("  P =", _fmt(P).replace("\n", "\n      "))
    print("  μ0 =", _fmt(mu0), f" β = {b}  γ = {g}  t_max = {prob.t_max}")
    print("  MPI σ =", res.policy.sigma.tolist(),
          f" average {orc.average_reward(P, mu0, b, res.policy.sigma):.6f}",
          f" discounted {orc.discounted_from_start(P, mu0, b, g, res.policy.sigma):.6f}")
    for T in range(1, prob.t_max + 1):
        sig = np.full(prob.n_states, T)
        print(f"  PP T={T}: average {orc.average_reward(P, mu0, b, sig):.6f}",
              f" discounted {orc.discounted_from_start(P, mu0, b, g, sig):.6f}")


REPORTS = {
    "theorem2_periodic": report_theorem2,
    "paper_pp_leaks": report_paper_pp,
    "negative_leakage_stationary": report_negative,
    "negative_leakage_any_mu0": report_negative,
    "paper_bridge": report_paper,
    "paper_uniform_bK": report_paper,
    "talli_average": report_talli,
}


def main(names: list[str]) -> None:
    settings.load_profile("ci")
    for name in names or list(search.SEARCHES):
        strategy, condition = search.SEARCHES[name]
        found = search.find_example(strategy, condition)
        print(f"{name}: {found}")
        REPORTS[name](found)
        print()


if __name__ == "__main__":
    main(sys.argv[1:])
