"""Certificate for proofs/theorem2_periodic_polling.md, Theorem 2(c) (exact rational
arithmetic): Theorem 2 as printed ("recurrent chain") is false, and μ0 != μ is not enough.

1. The flip chain P = [[0, 1], [1, 0]], μ0 = δ_0 (the minimal example hypothesis finds,
   checks/search.py "theorem2_periodic"): under PP Eve's belief is δ_{n mod 2}, so
   L_E(n; D) = 1 for every n and D, although the chain is recurrent (irreducible).
2. A 3-state chain of period 2 with cyclic classes {0} and {1, 2}, μ0 = δ_1: the blind
   law alternates between δ_0 and (0, 1/3, 2/3) from n = 1 on, μ = (1/2, 1/6, 1/3), and
   L_E(n; 1) = 1 for every n >= 1 (a point mass is always in the window).
3. Same chain, μ0 = (1/2, 1/2, 0) != μ but with mass 1/2 on each cyclic class: μ0 P = μ
   exactly, so L_E(n; D) = 0 for every n >= D + 1: the leakage vanishes.
goeformal's leakage_trace agrees with each to 1e-12.

    .venv/bin/python proofs/cert_periodic_counterexample.py
"""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
from _exact import frac_matrix, frac_vector, leakage, posteriors, require, stationary, vecmat

from goeformal.chains import MarkovSource
from goeformal.eavesdropping import EveModel, leakage_trace
from goeformal.scheduling import TimingPolicy

N = 40


def trace(P, mu0, T, D):
    src = MarkovSource(np.array(P, dtype=float), np.array(mu0, dtype=float))
    model = EveModel(src, TimingPolicy(np.full(len(P), T), T))
    return leakage_trace(model, np.arange(N + 1) % T == 0, D).leakage


def blind(P, mu0, n):
    out = [list(mu0)]
    for _ in range(n):
        out.append(vecmat(out[-1], P))
    return out


def main() -> None:
    # 1. flip chain
    P = frac_matrix([[0, 1], [1, 0]])
    mu0 = frac_vector([1, 0])
    mu = stationary(P)
    require(mu == [F(1, 2), F(1, 2)])
    laws = blind(P, mu0, N)
    require(all(laws[n] == ([F(1), F(0)] if n % 2 == 0 else [F(0), F(1)]) for n in range(N + 1)))
    post, _ = posteriors(P, mu0, (1, 1), (1,) * 8)
    require(post == laws[:8])  # Eve's exact belief is the blind law (Lemma 1)
    for T in (1, 2, 3):
        for D in (0, 1, 4):
            L = trace(P, mu0, T, D)
            require(np.abs(L - 1.0).max() <= 1e-12, (T, D, L))
    print("flip chain, μ0 = δ0: blind law δ_{n mod 2}, μ = (1/2, 1/2): L_E(n; D) = 1 for all n, D")

    # 2. period 2, classes {0} and {1, 2}, unbalanced μ0
    P = frac_matrix([[0, 1, 2], [1, 0, 0], [1, 0, 0]])
    mu = stationary(P)
    require(mu == frac_vector([3, 1, 2]))
    mu0 = frac_vector([0, 1, 0])
    laws = blind(P, mu0, N)
    for n in range(1, N + 1):
        require(laws[n] == (frac_vector([1, 0, 0]) if n % 2 == 1 else frac_vector([0, 1, 2])))
    L = trace(P, mu0, 2, 1)
    require(np.abs(L[1:] - 1.0).max() <= 1e-12)
    lim = leakage([frac_vector([1, 0, 0]), frac_vector([0, 1, 2])], mu)
    require(lim == 1.0)
    print("period 2, μ0 = δ1 (class masses 0, 1): blind law alternates δ0, (0, 1/3, 2/3); "
          f"μ = (1/2, 1/6, 1/3); L_E(n; 1) = 1 for n >= 1; L_E(n; 0) alternates 1 and "
          f"{leakage([frac_vector([0, 1, 2])], mu):.6f}")

    # 3. balanced class masses, μ0 != μ: converges (in one step)
    mu0 = frac_vector([1, 1, 0])
    require(mu0 != mu and vecmat(mu0, P) == mu)
    for D in (0, 1, 3):
        L = trace(P, mu0, 2, D)
        require(np.abs(L[D + 1 :]).max() <= 1e-12, (D, L))
    print("period 2, μ0 = (1/2, 1/2, 0) != μ, class masses (1/2, 1/2): μ0 P = μ exactly, so "
          "L_E(n; D) = 0 for n >= D + 1")
    print("OK")


if __name__ == "__main__":
    main()
